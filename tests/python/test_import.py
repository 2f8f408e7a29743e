"""The package imports and reports the crate version."""

import re

import lanempc


def test_version_is_semver() -> None:
    assert re.fullmatch(r"\d+\.\d+\.\d+", lanempc.__version__)


def test_compiled_module_is_private() -> None:
    from lanempc import _lanempc

    assert _lanempc.__version__ == lanempc.__version__
