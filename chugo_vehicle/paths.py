"""Locate the package's installed data (config files) in a source tree or a ROS install."""
from __future__ import annotations

from pathlib import Path

from chugo_vehicle.core.errors import ChugoError

_SOURCE_ROOT = Path(__file__).resolve().parent.parent


def share_dir() -> Path:
    """Return the directory holding ``config/`` (source tree first, then the ament share)."""
    if (_SOURCE_ROOT / 'config' / 'vehicle.yaml').is_file():
        return _SOURCE_ROOT
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory('chugo_vehicle'))
    except Exception as exc:  # PackageNotFoundError, or ament_index missing
        raise ChugoError(f'cannot find the chugo_vehicle share directory: {exc}') from None


def config_path(name: str) -> Path:
    """Return the path of a file under ``config/`` (e.g. ``vehicle.yaml``)."""
    path = share_dir() / 'config' / name
    if not path.is_file():
        raise ChugoError(f'missing config file {path}')
    return path
