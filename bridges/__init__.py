"""Bridges: gloved's poses re-encoded for other ecosystems, in a process of their own.

``gloved-bridge`` (:mod:`.main`) subscribes to the daemon over Zenoh like any client and hands
each pose to the enabled bridges: :mod:`.ros2` (ROS 2 topics as rmw_zenoh writes them, so a
ROS 2 system needs no bridge of its own) and :mod:`.osc` (Open Sound Control over UDP, with a
VRChat avatar-parameter preset). :mod:`.cdr` writes the CDR payloads, :mod:`.config` reads
``[ros2]`` and ``[osc]`` from gloved.toml. The bridges may import the daemon's wire contract
and config and the estimator (joint names, the skeleton); the daemon imports nothing of them.
docs/bridges.md is the user's page.
"""
