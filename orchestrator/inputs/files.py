"""Input files: regular files only, bounded in size, read as UTF-8 TOML, and archives
extracted within limits.

The reading itself is in :mod:`auv_cosim.models.files` (the FMUs read parameter files with it
too); this module adds the limits of archives (SSP files, FMUs): the number of members,
the size of each member and of all together, checked against the archive's directory
before anything is extracted and again while extracting (a member that inflates beyond
what the directory declares is cut off and refused), member names that stay inside the
target folder, and no encrypted members or unknown compression methods.
"""
from __future__ import annotations

import os
import stat
import struct
import zipfile
import zlib
from pathlib import Path, PurePosixPath

from auv_cosim.models.errors import AuvCosimError
from auv_cosim.models.files import (MAX_INPUT_BYTES, MAX_TOML_DEPTH, InputFileError, read_input_file, read_text_file,
                                    read_toml_file)

#: Largest archive file (SSP, FMU) (bytes): the exported SSP of this project is about 4 MB.
MAX_ARCHIVE_BYTES = 256 << 20
#: Most members of an archive (-).
MAX_ARCHIVE_MEMBERS = 10_000
#: Largest uncompressed size of all members of an archive together (bytes).
MAX_EXTRACTED_BYTES = 1 << 30
_COMPRESSION = {zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED}
_CHUNK = 1 << 20


class ArchiveError(AuvCosimError, ValueError):
    """An archive is not a usable zip file or goes beyond the limits."""


def _member_path(name: str, where: str) -> PurePosixPath:
    path = PurePosixPath(name.replace("\\", "/"))
    if path.is_absolute() or ".." in path.parts or (path.parts and ":" in path.parts[0]) or "\0" in name:
        raise ArchiveError(f"{where}: member {name[:200]!r} would be extracted outside the target folder")
    return path


def check_archive_file(path: Path, what: str) -> None:
    """Refuse what is not a regular file of at most :data:`MAX_ARCHIVE_BYTES`."""
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise ArchiveError(f"{what} {str(path)!r} not found") from None
    except (OSError, ValueError) as exc:
        raise ArchiveError(f"{what} {str(path)[:200]!r} cannot be read: {exc}") from None
    if not stat.S_ISREG(info.st_mode):
        raise ArchiveError(f"{what} {str(path)!r} is not a regular file")
    if info.st_size > MAX_ARCHIVE_BYTES:
        raise ArchiveError(f"{what} {str(path)!r} is {info.st_size} bytes, more than the limit of "
                           f"{MAX_ARCHIVE_BYTES} bytes")


def _declared_entries(path: Path) -> int | None:
    """The member count in the archive's end-of-directory record (None if unreadable; the
    zipfile module then gives the error). Uses the zipfile module's own reader of it."""
    try:
        with open(path, "rb") as fh:
            end = zipfile._EndRecData(fh)  # noqa: SLF001 - the record zipfile itself reads first
        return None if end is None else int(end[zipfile._ECD_ENTRIES_TOTAL])  # noqa: SLF001
    except (OSError, AttributeError, IndexError, ValueError, struct.error):
        return None


def extract_archive(path: Path, target: Path, what: str = "archive") -> list[str]:
    """Extract the zip file ``path`` into ``target`` within the limits above; returns the
    member names. Every problem is one :class:`ArchiveError` naming the file."""
    path, target = Path(path), Path(target)
    check_archive_file(path, what)
    where = f"{what} {path.name!r}"
    entries = _declared_entries(path)
    if entries is not None and entries > MAX_ARCHIVE_MEMBERS:  # before zipfile reads the whole directory
        raise ArchiveError(f"{where} has {entries} members, more than the limit of {MAX_ARCHIVE_MEMBERS}")
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, EOFError, ValueError, NotImplementedError) as exc:
        raise ArchiveError(f"{where} is not a zip file ({exc})") from None
    except OSError as exc:
        raise ArchiveError(f"{where} cannot be read: {exc.strerror or exc}") from None
    try:
        with archive as z:
            infos = z.infolist()
            if len(infos) > MAX_ARCHIVE_MEMBERS:
                raise ArchiveError(f"{where} has {len(infos)} members, more than the limit of {MAX_ARCHIVE_MEMBERS}")
            declared = sum(i.file_size for i in infos)
            if declared > MAX_EXTRACTED_BYTES:
                raise ArchiveError(f"{where} would extract to {declared} bytes, more than the limit of "
                                   f"{MAX_EXTRACTED_BYTES} bytes")
            for info in infos:
                _member_path(info.filename, where)
                if info.flag_bits & 0x1:
                    raise ArchiveError(f"{where}: member {info.filename!r} is encrypted")
                if info.compress_type not in _COMPRESSION:
                    raise ArchiveError(f"{where}: member {info.filename!r} uses compression method "
                                       f"{info.compress_type}; only stored and deflated members are read")
            for info in infos:
                _extract_member(z, info, target, where)
            return [i.filename for i in infos]
    except ArchiveError:
        raise
    except zipfile.BadZipFile as exc:
        raise ArchiveError(f"{where} is damaged: {exc}") from None
    except (zlib.error, EOFError, NotImplementedError, RuntimeError, ValueError) as exc:
        raise ArchiveError(f"{where} cannot be extracted: {type(exc).__name__}: {exc}") from None
    except OSError as exc:
        raise ArchiveError(f"{where} cannot be extracted to {str(target)!r}: {exc.strerror or exc}") from None


def _extract_member(z: zipfile.ZipFile, info: zipfile.ZipInfo, target: Path, where: str) -> None:
    out = target.joinpath(*_member_path(info.filename, where).parts)
    if info.is_dir():
        out.mkdir(parents=True, exist_ok=True)
        return
    out.parent.mkdir(parents=True, exist_ok=True)
    written = 0
    with z.open(info) as src, open(out, "wb") as dst:
        while True:
            chunk = src.read(_CHUNK)
            if not chunk:
                break
            written += len(chunk)
            if written > info.file_size:
                raise ArchiveError(f"{where}: member {info.filename!r} inflates beyond its declared "
                                   f"{info.file_size} bytes")
            dst.write(chunk)


__all__ = ["MAX_INPUT_BYTES", "MAX_TOML_DEPTH", "MAX_ARCHIVE_BYTES", "MAX_ARCHIVE_MEMBERS", "MAX_EXTRACTED_BYTES",
           "InputFileError", "ArchiveError", "read_input_file", "read_text_file", "read_toml_file",
           "check_archive_file", "extract_archive"]
