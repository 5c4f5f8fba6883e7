"""The README's layout table is the import rule: every room imports only what the table says.

The table (README, "Layout") names each folder, its import name and what it may import of the
project. This test reads that table, parses every module of every room with ``ast`` and fails on
an import the table does not allow, naming the file and the line.
"""

from __future__ import annotations

import ast
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[1]
ROOMS = ("daemon", "drivers", "estimator", "modelling", "bridges")


def layout_rules() -> dict[str, set[str]]:
    """Room -> what it may import, from the README's layout table: rooms (``estimator``) or
    single modules of a room (``drivers.recording_format``)."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Layout", 1)[1].split("\n## ", 1)[0]
    rules: dict[str, set[str]] = {}
    for line in section.splitlines():
        m = re.match(r"\|\s*`(\w+)/`\s*\(`gloved\.(\w+)`\)\s*\|[^|]*\|\s*([^|]*?)\s*\|", line)
        if not m:
            continue
        folder, name, may = m.groups()
        assert folder == name, f"README layout: {folder}/ installs as gloved.{name}"
        rules[name] = set() if may == "nothing of ours" else {r.strip() for r in may.split(",")}
    return rules


def project_imports(source: str, package: list[str]) -> list[tuple[int, str]]:
    """(line, module) for every import of the project in one module's ``source``, made absolute;
    ``package`` is the module's package, e.g. ``["gloved", "drivers"]``."""
    tree = ast.parse(source)
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                module = ".".join([*base, *([node.module] if node.module else [])])
            else:
                module = node.module or ""
            out.append((node.lineno, module))
            if module == "gloved":  # from gloved import daemon
                out += [(node.lineno, f"gloved.{alias.name}") for alias in node.names]
    top = {"gloved", *ROOMS}
    return [(line, m) for line, m in out if m.split(".")[0] in top]


def allows(entries: set[str], module: str) -> bool:
    """Whether ``module`` (``drivers.base``, without ``gloved.``) is one of ``entries`` or inside
    one of them."""
    return any(module == e or module.startswith(e + ".") for e in entries)


def test_the_readme_states_a_rule_for_every_room():
    assert set(layout_rules()) == set(ROOMS)


def test_every_room_imports_only_what_the_readme_allows():
    rules = layout_rules()
    wrong = []
    for room in ROOMS:
        allowed = {room, *rules[room]}
        for path in sorted((ROOT / room).rglob("*.py")):
            package = ["gloved", room, *path.relative_to(ROOT / room).parent.parts]
            for line, module in project_imports(path.read_text(encoding="utf-8"), package):
                parts = module.split(".")
                if parts[0] != "gloved":
                    wrong.append(
                        f"{path.relative_to(ROOT)}:{line}: imports {module} by its "
                        f"folder name; use gloved.{module}"
                    )
                elif len(parts) < 2 or not allows(allowed, ".".join(parts[1:])):
                    wrong.append(
                        f"{path.relative_to(ROOT)}:{line}: {room} imports {module}, "
                        f"the README allows {sorted(rules[room]) or 'nothing of ours'}"
                    )
    assert not wrong, "\n".join(wrong)


def test_the_bridges_are_imported_by_no_room_and_import_no_driver():
    rules = layout_rules()
    assert not any(allows(rules[room], "bridges") for room in ROOMS if room != "bridges")
    assert not allows(rules["bridges"], "drivers.base")
    assert allows(rules["bridges"], "daemon.wire") and not allows(rules["bridges"], "daemon.reader")


def test_a_module_entry_allows_that_module_only():
    assert layout_rules()["daemon"] >= {"drivers", "estimator"}
    entries = {"estimator", "drivers.recording_format"}
    assert allows(entries, "estimator.joints") and allows(entries, "drivers.recording_format")
    assert not allows(entries, "drivers.base") and not allows(entries, "drivers.recording_formats")


def test_relative_and_folder_name_imports_count_as_the_room_they_reach():
    src = (
        "from ..estimator import joints\nfrom . import base\nimport numpy\n"
        "from gloved import daemon\nimport drivers.base\n"
    )
    assert project_imports(src, ["gloved", "drivers"]) == [
        (1, "gloved.estimator"),
        (2, "gloved.drivers"),
        (4, "gloved"),
        (4, "gloved.daemon"),
        (5, "drivers.base"),
    ]
