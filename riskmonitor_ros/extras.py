"""Optional parts of the package and the pip extra that installs each.

The monitor itself (node, replay, record, score, watch, demo) needs only the run-time packages.
The benchmark world (`riskmonitor sim`, `riskmonitor bench paper`) also needs highway-env,
gymnasium and scipy, from the `sim` extra: about half of a fresh install's pip time, which the
demo should not wait for.
"""


class MissingExtraError(ImportError):
    """An optional part was used without the packages of its pip extra."""


def missing_extra(extra, what, error):
    """Return the error to raise from `error` (a ModuleNotFoundError) importing `what`."""
    package = (error.name or '?').split('.')[0]
    return MissingExtraError(
        f"{what} needs the Python package '{package}' of riskmonitor_ros's '{extra}' "
        f"extra; install the package with it (in a source checkout: pip install -e "
        f"'.[{extra}]', or `make setup`, which installs every extra)")
