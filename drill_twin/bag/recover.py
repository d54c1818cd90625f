"""Rebuild a complete, readable bag from an unfinished or damaged one (``drill-twin bag recover``).

What it repairs:

- an unfinished MCAP (a killed recorder, a full disk): no summary, no footer, no
  ``metadata.yaml``, perhaps a record cut off at the end;
- corrupt chunks anywhere: a CRC mismatch (when the chunk has a CRC), data that does not
  decompress, or records that do not parse. A bad chunk is skipped and the scan goes on at the
  next record (its length field, if the damage spared it), else at the next chunk of the summary's
  chunk index (when the footer and summary are intact, CRC checked), else at the next place that
  holds a chunk record that reads. Every readable chunk is kept. Lost messages are counted from
  the chunk index and message index records where they survive, with the chunk's time span;
- a complete MCAP whose ``metadata.yaml`` is missing or stale: only ``metadata.yaml`` is written.

Everything is checked before anything is written: the file is scanned once read-only (so a
foreign file -- not MCAP, another profile, nothing readable -- is refused with nothing created),
then copied into a fresh :class:`~drill_twin.bag.writer.BagWriter` in a temporary directory next
to the result, which is moved into place only once complete. A failure while writing (a full
disk) leaves the original untouched and nothing behind. Repaired in place, the original is kept as
``<name>.mcap.damaged`` (``.damaged.2``, ``.damaged.3``, ... if that exists).
"""
import errno
import logging
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import List, Optional, Tuple, Union

from ..errors import BagError
from .constants import MCAP_SUFFIX, METADATA_FILE, QOS_KEY, TYPE_HASH_KEY
from .metadata import TopicHandle, bag_file_name, metadata_dict, write_metadata_yaml
from .reader import BagReader, find_mcap_files, read_summary
from .scan import LostData, ScanResult, Scanner, Sink
from .writer import BagWriteError, BagWriter

__all__ = ['recover', 'recover_bag', 'Recovery', 'LostData', 'DAMAGED_SUFFIX']

DAMAGED_SUFFIX = '.damaged'  # the original file is kept under <name>.mcap.damaged
_log = logging.getLogger(__name__)


@dataclass
class Recovery:
    """What :func:`recover_bag` did.

    Attributes
    ----------
    source : Path
        The MCAP file read.
    bag : Path
        The recovered bag: a directory, or the ``.mcap`` file of a lone file repaired in place.
    action : str
        ``'rebuilt'`` (a new MCAP was written), ``'metadata'`` (the MCAP was complete; only
        ``metadata.yaml`` was written) or ``'untouched'`` (the bag was complete and readable).
    messages : int
        Messages in the recovered bag.
    lost : list of LostData
        The unreadable stretches, in file order.
    untyped : int
        Readable messages dropped because their channel or schema record was lost.
    expected : int or None
        Messages the file should hold, from its intact summary statistics (None if none).
    damaged : Path or None
        Where the original file was kept (in-place repair only).
    """

    source: Path
    bag: Path
    action: str
    messages: int
    lost: List[LostData] = field(default_factory=list)
    untyped: int = 0
    expected: Optional[int] = None
    damaged: Optional[Path] = None

    @property
    def lost_messages(self) -> Optional[int]:
        """Messages lost in total (None if some stretch has an unknown count)."""
        if self.expected is not None:
            return self.expected - self.messages
        if any(item.messages is None for item in self.lost):
            return None
        return sum(item.messages for item in self.lost) + self.untyped

    def lines(self) -> List[str]:
        """Format the report: one line per lost stretch, then a summary line."""
        out = [f'{self.source}: {item.describe()}' for item in self.lost]
        if self.untyped:
            out.append(f'{self.source}: {self.untyped} readable messages dropped: their channel '
                       'or schema record was in a lost chunk')
        if self.action == 'untouched':
            out.append(f'{self.bag}: complete and readable; left untouched')
            return out
        if self.action == 'metadata':
            out.append(f'{self.bag}: the MCAP is complete ({self.messages} messages); wrote '
                       f'{METADATA_FILE}')
            return out
        lost = self.lost_messages
        tail = ('' if not self.lost and not self.untyped
                else f', {lost} lost' if lost is not None else ', an unknown number lost')
        of = f' of {self.expected}' if self.expected is not None else ''
        kept = f' (original kept as {self.damaged.name})' if self.damaged else ''
        out.append(f'{self.bag}: rebuilt with {self.messages}{of} messages{tail}{kept}')
        return out


# -- locating the file ----------------------------------------------------------------------------

def _source(path: Path) -> Tuple[Path, Optional[Path]]:
    """Return ``(mcap file, bag directory or None)`` for a bag directory or an ``.mcap`` file."""
    if not path.exists():
        raise BagError(path, 'does not exist')
    if path.is_dir():
        files = find_mcap_files(path)
        if not files:
            raise BagError(path, f'holds no {MCAP_SUFFIX} file; nothing to recover')
        if len(files) > 1:
            raise BagError(path, f'holds {len(files)} {MCAP_SUFFIX} files; '
                           'recover them one at a time')
        return files[0], path
    bag_dir = path.parent if path.name == bag_file_name(path.parent) else None
    return path, bag_dir


# -- the scan ------------------------------------------------------------------------------------

def _scan(source: Path, sink: Sink) -> ScanResult:
    try:
        with open(source, 'rb') as f:
            return Scanner(source, f, sink).run()
    except BagWriteError:
        raise
    except OSError as err:
        if isinstance(err, BagError):
            raise
        raise BagError(source, f'cannot be read: {err.strerror or err}') from None


# -- writing -------------------------------------------------------------------------------------

def _metadata_is_current(bag_dir: Path, scan: ScanResult) -> bool:
    try:
        with BagReader(bag_dir) as reader:
            return (reader.metadata is not None
                    and reader.metadata.get('message_count') == scan.expected)
    except BagError:
        return False


def _write_metadata_only(source: Path, bag_dir: Path) -> None:
    """Write ``metadata.yaml`` for a complete MCAP, from its summary."""
    with open(source, 'rb') as f:
        _, summary, _ = read_summary(f, os.fstat(f.fileno()).st_size)
    topics = []
    for cid, channel in sorted(summary.channels.items()):
        schema = summary.schemas.get(channel.schema_id)
        topics.append(TopicHandle(channel.topic, schema.name if schema else '', cid,
                                  channel.metadata.get(QOS_KEY, ''),
                                  channel.metadata.get(TYPE_HASH_KEY, '')))
    stats = summary.statistics
    info = metadata_dict(source.name, topics, dict(stats.channel_message_counts),
                         stats.message_start_time, stats.message_end_time)
    try:
        write_metadata_yaml(bag_dir, info)
    except OSError as err:
        raise BagError(bag_dir, f'{METADATA_FILE} cannot be written ({err.strerror or err}); '
                       'nothing was changed') from None


def _write_failure(err: BaseException) -> str:
    """Return the cause of a failed write, for a one-line message."""
    cause = getattr(err, 'cause', None)
    if isinstance(cause, OSError):
        return cause.strerror or str(cause)
    if isinstance(err, BagError):
        return str(err.problem).split(';')[0]
    return getattr(err, 'strerror', None) or str(err)


def _rebuild(source: Path, parent: Path, name: str) -> Tuple[Path, Path, ScanResult]:
    """Copy what reads of ``source`` into ``<tmp>/<name>`` under ``parent``.

    Returns ``(temporary root, bag directory inside it, scan)``; the caller moves the bag and
    removes the root. Raises BagError (nothing left behind) if it cannot be written.
    """
    try:
        tmp_root = Path(tempfile.mkdtemp(prefix='.recover-', dir=parent))
    except OSError as err:
        raise BagError(source, f'the recovered bag cannot be written in {parent} '
                       f'({err.strerror or err}); the original is untouched') from None
    try:
        with BagWriter(tmp_root / name) as writer:
            scan = _scan(source, Sink(writer))
        return tmp_root, tmp_root / name, scan
    except OSError as err:   # BagWriteError, BagError of the writer, or a raw OSError
        shutil.rmtree(tmp_root, ignore_errors=True)
        raise BagError(source, f'the recovered bag cannot be written ({_write_failure(err)}); '
                       'the original is untouched') from None
    except BaseException:
        shutil.rmtree(tmp_root, ignore_errors=True)
        raise


def _claim(original: Path) -> Tuple[Path, bool]:
    """Keep ``original`` under a name no other file has: ``<name>.damaged``, ``.damaged.2``, ...

    Returns ``(that name, linked)``: a hard link when the file system has them (the original
    keeps its name until the rebuilt file replaces it), else the original renamed.
    """
    base = original.with_name(original.name + DAMAGED_SUFFIX)
    for n in range(1, 10_000):
        candidate = base if n == 1 else base.with_name(f'{base.name}.{n}')
        try:
            os.link(original, candidate)
            return candidate, True
        except FileExistsError:
            continue
        except OSError as err:
            if err.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK):
                raise
            if candidate.exists():
                continue
            os.rename(original, candidate)
            return candidate, False
    raise BagError(original, f'has too many {DAMAGED_SUFFIX} copies beside it')


def _put_in_place(source: Path, bag_dir: Optional[Path], tmp_bag: Path) -> Path:
    """Replace ``source`` by the rebuilt MCAP (and metadata.yaml); return the kept original."""
    rebuilt = source.with_name(bag_file_name(tmp_bag)) if bag_dir is not None else source
    try:
        damaged, linked = _claim(source)
    except OSError as err:
        raise BagError(source, f'cannot be kept aside ({err.strerror or err}); the original '
                       'is untouched') from None
    try:
        os.replace(tmp_bag / bag_file_name(tmp_bag), rebuilt)
    except OSError as err:
        if linked:
            damaged.unlink()
        else:
            os.rename(damaged, source)
        raise BagError(source, f'the recovered file cannot be put in place '
                       f'({err.strerror or err}); the original is untouched') from None
    if linked and rebuilt != source:
        source.unlink()
    if bag_dir is not None:
        try:
            os.replace(tmp_bag / METADATA_FILE, bag_dir / METADATA_FILE)
        except OSError as err:
            raise BagError(bag_dir, f'{METADATA_FILE} cannot be put in place '
                           f'({err.strerror or err}); run recover again') from None
    return damaged


def recover_bag(path: Union[str, Path], out: Union[str, Path, None] = None) -> Recovery:
    """Rebuild a complete, readable bag from an unfinished or damaged one; say what was lost.

    Parameters
    ----------
    path : str or Path
        A bag directory, or one ``.mcap`` file.
    out : str or Path, optional
        A new bag directory to write (refused if it exists). By default the bag is repaired in
        place: the original file is kept as ``<name>.mcap.damaged`` (or ``.damaged.N``), the
        rebuilt file takes its place, and ``metadata.yaml`` is written (for a bag directory). A
        bag that is complete and reads cleanly is left untouched; a complete MCAP with a
        missing or stale ``metadata.yaml`` only gets a new ``metadata.yaml``.

    Returns
    -------
    Recovery
        The result and what was lost (:meth:`Recovery.lines` formats it).

    Raises
    ------
    BagError
        If the path is missing, is not a rosbag2 MCAP, holds nothing readable, the output
        exists, or the result cannot be written (the original is then untouched and nothing is
        left behind).
    """
    path = Path(path)
    source, bag_dir = _source(path)
    if out is not None:
        out = Path(out)
        if out.exists() or out.is_symlink():
            raise BagError(out, 'already exists; refusing to overwrite it')
    scan = _scan(source, Sink())
    if scan.kept == 0 and scan.untyped:
        raise BagError(source, f'its {scan.untyped} readable messages cannot be typed: the '
                       'schema and channel records were in the lost part '
                       f'({scan.lost[0].reason if scan.lost else "not found"}); '
                       'nothing recovered')
    if scan.kept == 0 and scan.channels == 0 and scan.lost:
        raise BagError(source, 'holds no readable channel or message after its header '
                       f'({scan.lost[0].reason}); nothing to recover')
    if out is not None:
        return _recover_to(source, out)
    target = bag_dir if bag_dir is not None else source
    if scan.complete:
        if bag_dir is None or _metadata_is_current(bag_dir, scan):
            return Recovery(source, target, 'untouched', scan.kept, expected=scan.expected)
        _write_metadata_only(source, bag_dir)
        return Recovery(source, target, 'metadata', scan.kept, expected=scan.expected)
    parent = bag_dir if bag_dir is not None else source.parent
    name = bag_dir.name if bag_dir is not None else source.stem
    tmp_root, tmp_bag, scan = _rebuild(source, parent, name)
    try:
        damaged = _put_in_place(source, bag_dir, tmp_bag)
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
    return Recovery(source, target, 'rebuilt', scan.kept, scan.lost, scan.untyped,
                    scan.expected, damaged)


def _recover_to(source: Path, out: Path) -> Recovery:
    created: List[Path] = []
    parent = out.parent
    while not parent.exists():
        created.append(parent)
        parent = parent.parent
    try:
        for directory in reversed(created):
            directory.mkdir()
    except OSError as err:
        _remove_dirs(created)
        raise BagError(out, f'cannot be created: {err.strerror or err}') from None
    try:
        tmp_root, tmp_bag, scan = _rebuild(source, out.parent, out.name)
    except BaseException:
        _remove_dirs(created)
        raise
    try:
        if out.exists():
            raise BagError(out, 'appeared while recovering; refusing to overwrite it')
        os.rename(tmp_bag, out)
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
    return Recovery(source, out, 'rebuilt', scan.kept, scan.lost, scan.untyped, scan.expected)


def _remove_dirs(created: List[Path]) -> None:
    for directory in created:   # deepest first
        try:
            directory.rmdir()
        except OSError:
            pass


def recover(path: Union[str, Path], out: Union[str, Path, None] = None) -> Path:
    """Rebuild a complete, readable bag (see :func:`recover_bag`); return its path.

    What was lost (and where the original was kept) is logged as warnings on the
    ``drill_twin.bag.recover`` logger -- with no logging configured, Python prints them on
    stderr -- and a clean result at info level.

    Raises
    ------
    BagError
        As :func:`recover_bag`.
    """
    result = recover_bag(path, out)
    lossy = bool(result.lost or result.untyped)
    for line in result.lines():
        (_log.warning if lossy else _log.info)(line)
    return result.bag
