"""Where the bundled data lives: sample bags and the default checkpoint, installed or not."""
from pathlib import Path

PACKAGE = 'riskmonitor_ros'
DATA_DIR = Path(__file__).resolve().parent / 'data'
DEFAULT_CHECKPOINT = DATA_DIR / 'default_riskmonitor.safetensors'
SOURCE_BAGS = Path(__file__).resolve().parent.parent / 'bags'  # the sample bags of a checkout


def _share_dirs():
    """Yield candidate share/riskmonitor_ros directories: the ament index, then the source."""
    try:
        from ament_index_python.packages import get_package_share_directory
        from ament_index_python.packages import PackageNotFoundError
        try:
            yield Path(get_package_share_directory(PACKAGE))
        except (PackageNotFoundError, OSError):  # OSError: no AMENT_PREFIX_PATH (no ROS env)
            pass
    except ImportError:
        pass
    yield SOURCE_BAGS.parent  # a source checkout (editable install)


def sample_bags():
    """Return the bundled sample token bags (directories with metadata.yaml), sorted."""
    for share in _share_dirs():
        bags = sorted(p.parent for p in (share / 'bags').glob('*/metadata.yaml'))
        if bags:
            return bags
    raise FileNotFoundError('no bundled sample bags found (looked in the ament index and '
                            'beside the package); pass --bags')


def default_checkpoint():
    """Return the path of the bundled RiskMonitor checkpoint."""
    if not DEFAULT_CHECKPOINT.is_file():
        raise FileNotFoundError(f'{DEFAULT_CHECKPOINT}: bundled checkpoint missing; pass '
                                '--checkpoint')
    return DEFAULT_CHECKPOINT
