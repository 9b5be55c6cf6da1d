"""The package version (read by hatch; re-exported as ``ptpopt.__version__``)."""

__version__ = "0.1.0"
