"""The helper that turns a missing dependency into a failure under CI."""

from __future__ import annotations

import pytest

from .conftest import require


def test_missing_module_skips_locally_and_fails_under_ci(monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match="no_such_module_ptpopt"):
        require("no_such_module_ptpopt")
    for value in ("1", "true"):
        monkeypatch.setenv("CI", value)
        with pytest.raises(pytest.fail.Exception, match="CI is set"):
            require("no_such_module_ptpopt")
    monkeypatch.setenv("CI", "0")
    with pytest.raises(pytest.skip.Exception):
        require("no_such_module_ptpopt")


def test_missing_binary_fails_under_ci_and_found_ones_are_returned(monkeypatch):
    monkeypatch.setenv("CI", "1")
    with pytest.raises(pytest.fail.Exception, match="executable"):
        require("no-such-binary-ptpopt", "nor-this-one", binary=True)
    assert require("no-such-binary-ptpopt", "sh", binary=True).endswith("sh")
    assert require("no_such_module_ptpopt", "json").__name__ == "json"
