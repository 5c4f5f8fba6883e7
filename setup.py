"""What pyproject.toml cannot say in a stable form: the compiled estimator kernel.

``estimator/_kernel.pyx`` (Cython, in the build requirements) becomes
``gloved.estimator._kernel``. Optional: without a C compiler the install still succeeds and the
estimator takes its numpy path, logging a warning that says so (``tests/test_kernel.py``
then fails, so CI notices).
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension("gloved.estimator._kernel", ["estimator/_kernel.pyx"], optional=True),
    ]
)
