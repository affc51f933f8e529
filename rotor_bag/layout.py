"""Where a bag's files lie: rosbag2's folder layout, or one ``.mcap`` file (no ROS).

``ros2 bag record -s mcap -o NAME`` writes a folder ``NAME/`` holding
``NAME_0.mcap`` and, when the recording is closed, ``metadata.yaml``
(``rosbag2_bagfile_information``, format version 9). That folder is what
``ros2 bag info/play`` and ``rosbags``' ``AnyReader`` open. A path ending in
``.mcap`` is the single-file form (the same MCAP file, no folder, no
``metadata.yaml``), which MCAP tools such as Foxglove open directly.
"""

from __future__ import annotations

from pathlib import Path, PurePath
from typing import Any

import yaml

from rotor_base.bounded import brief, load_yaml

METADATA_FILE = "metadata.yaml"
MCAP_SUFFIX = ".mcap"


class BagLayoutError(ValueError):
    """A path that is neither a bag folder nor an ``.mcap`` file we can use."""


def is_single_file(path: str | Path) -> bool:
    """Whether ``path`` names the single-file form (it ends in ``.mcap``)."""
    return Path(path).suffix == MCAP_SUFFIX


def data_file_for(folder: str | Path) -> Path:
    """The MCAP file rosbag2 writes first in a bag folder: ``NAME/NAME_0.mcap``."""
    folder = Path(folder)
    return folder / f"{folder.name}_0{MCAP_SUFFIX}"


def _is_bag_file(p: Path) -> bool:
    return p.is_file() and (p.name == METADATA_FILE or p.suffix == MCAP_SUFFIX)


def clear_for_writing(path: Path, overwrite: bool, exists_error: type[Exception]) -> None:
    """Make room for a new bag at ``path`` (folder or file).

    Raises ``exists_error`` when something is there and ``overwrite`` is
    false, and :class:`BagLayoutError` when replacing it would delete what is
    not a bag: a folder is emptied only if it holds nothing but
    ``metadata.yaml`` and ``.mcap`` files (``--bag ~ --overwrite`` must not
    wipe a home folder).
    """
    if not path.exists() and not path.is_symlink():
        return
    if not overwrite:
        raise exists_error(f"bag '{path}' exists (pass overwrite to replace it)")
    if is_single_file(path):
        if path.is_dir():
            raise BagLayoutError(f"'{path}' is a folder, expected an .mcap file to replace")
        path.unlink()
        return
    if not path.is_dir():
        raise BagLayoutError(f"'{path}' is a file, not a bag folder: not replacing it "
                             "(a single-file bag is named *.mcap)")
    entries = list(path.iterdir())
    foreign = [p.name for p in entries if not _is_bag_file(p)]
    if foreign:
        raise BagLayoutError(f"'{path}' holds files that are not a bag's ({', '.join(foreign[:3])}"
                             f"{'...' if len(foreign) > 3 else ''}): not replacing it")
    for p in entries:
        p.unlink()


def write_metadata(folder: Path, info: dict[str, Any]) -> Path:
    """Write ``metadata.yaml`` (atomically: a reader never sees half of it)."""
    target = folder / METADATA_FILE
    tmp = target.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False),
                   encoding="utf-8")
    tmp.replace(target)
    return target


def read_metadata(folder: str | Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` of a bag folder (BagLayoutError if unusable)."""
    target = Path(folder) / METADATA_FILE
    try:
        doc = load_yaml(target.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise BagLayoutError(f"'{target}' cannot be read as rosbag2 metadata "
                             f"({type(err).__name__})") from err
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagLayoutError(f"'{target}' has no rosbag2_bagfile_information mapping")
    return info


def data_file(path: str | Path) -> Path:
    """The MCAP file of a bag given as its folder or as the file itself.

    A folder with ``metadata.yaml`` gives the file it lists (storage ``mcap``,
    one file: we do not split bags). A folder without it (a recording killed
    before it closed) gives its one ``.mcap`` file, so that what was written
    can still be read. Anything else is a :class:`BagLayoutError`.
    """
    p = Path(path)
    if not p.is_dir():
        return p
    if (p / METADATA_FILE).exists():
        info = read_metadata(p)
        storage = info.get("storage_identifier")
        files = info.get("relative_file_paths") or []
        if storage != "mcap":
            raise BagLayoutError(f"bag folder '{p}' has storage {brief(storage)}, expected "
                                 "'mcap'")
        if not isinstance(files, list) or len(files) != 1:
            raise BagLayoutError(f"bag folder '{p}' lists {brief(files)}: expected one .mcap "
                                 "file (split bags are not supported)")
        return p / PurePath(str(files[0])).name
    found = sorted(p.glob(f"*{MCAP_SUFFIX}"))
    if len(found) != 1:
        raise BagLayoutError(f"'{p}' is a folder with no {METADATA_FILE} and {len(found)} "
                             ".mcap files: expected a rosbag2 bag folder or an .mcap file")
    return found[0]
