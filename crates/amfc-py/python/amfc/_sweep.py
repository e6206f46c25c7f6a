"""amfc.sweep: a sweep's rows as a DataFrame, run here on threads or on a Dask cluster."""

import os
from typing import Any, Dict, Iterator, List, Mapping, Optional, Sequence, Union

import numpy as np

from amfc._amfc import Sweep, SweepInterrupted, _check_jobs

__all__ = ["sweep", "sweep_chunks"]

# With a Dask client, the cases are cut into this many chunks per worker thread: enough to keep
# every thread busy when cases take unequal times, few enough that each task runs for a while.
CHUNKS_PER_THREAD = 4

def _run_chunk(sw: Sweep, indices: Sequence[int], jobs: int) -> Dict[str, np.ndarray]:
    """Runs some cases of a sweep (on a Dask worker: `sw` arrives pickled as its texts)."""
    return sw.run_cases(list(indices), jobs)


def _concatenate(parts: List[Dict[str, np.ndarray]], names: Sequence[str]) -> Dict[str, np.ndarray]:
    return {name: np.concatenate([p[name] for p in parts]) for name in names}


def _chunks(n_cases: int, n_chunks: int) -> List[List[int]]:
    n_chunks = max(1, min(n_chunks, n_cases))
    return [c.tolist() for c in np.array_split(np.arange(n_cases), n_chunks) if len(c)]


def _table(columns: Dict[str, np.ndarray], names: Sequence[str]) -> Any:
    """The columns as a DataFrame, or as a dict of arrays when pandas is not installed."""
    try:
        import pandas as pd
    except ImportError:
        return {name: columns[name] for name in names}
    return pd.DataFrame({name: columns[name] for name in names}, columns=list(names))


def _open(
    sweep_or_path: Union[Sweep, str, "os.PathLike[str]"], overrides: Optional[Mapping[str, Any]]
) -> Sweep:
    """The sweep given, or read from its path with the overrides."""
    if isinstance(sweep_or_path, Sweep):
        if overrides:
            raise TypeError("overrides go with a sweep file's path; this Sweep is already built")
        return sweep_or_path
    return Sweep.from_toml(sweep_or_path, overrides=dict(overrides) if overrides else None)


def _client_threads(client: Any) -> int:
    """The number of threads of the client's workers (at least 1)."""
    return max(1, sum(client.nthreads().values()))


def sweep(
    sweep_or_path: Union[Sweep, str, "os.PathLike[str]"],
    jobs: int = 0,
    client: Any = None,
    overrides: Optional[Mapping[str, Any]] = None,
) -> Any:
    """Runs a sweep: every case with every controller, one row each.

    The rows are those of ``amfc sweep``'s CSV, in the same order and with the same columns
    (:attr:`Sweep.columns`: ``case``, ``controller``, the swept keys, the metrics, ``error``). A
    metric that does not exist (no rise, never settles) and every metric of a failed case is NaN
    (an empty CSV cell); a failed case's message is in ``error`` (None for the others), and the
    sweep goes on (in a DataFrame, a missing error is pandas' missing value: ``df.error.isna()``).
    The draws are fixed by the sweep's seed, so the rows are the same for any
    ``jobs`` and on a cluster.

    Parameters
    ----------
    sweep_or_path : Sweep, str or os.PathLike
        A :class:`Sweep`, or the path of a sweep file (read with :meth:`Sweep.from_toml`).
    jobs : int, default 0
        Threads per run: 1 to 1024, or 0 for one per core (as ``amfc sweep --jobs``). With ``client``, the threads each Dask task uses,
        0 meaning 1 (the workers' threads are the parallelism).
    client : dask.distributed.Client, optional
        Runs the cases on the client's cluster: cut into about 4 chunks per worker thread, each
        chunk a task that rebuilds the sweep from its pickled texts (the workers need amfc, not
        the sweep's files), gathered back in case order. Install with ``pip install amfc[dask]``.
    overrides : dict of str to value, optional
        With a path, keys of the base scenario to change, like ``amfc sweep --set``.

    Returns
    -------
    pandas.DataFrame or dict of str to numpy.ndarray
        One row per case and controller; a dict of column arrays when pandas is not installed.

    Raises
    ------
    ScenarioError
        When the sweep file or its base scenario is invalid, or when the environment variable
        ``AMFC_SIMD`` names an instruction set the lanes cannot use (the message of
        ``amfc sweep``, which exits 2).
    TypeError
        For overrides with a built :class:`Sweep`, an override value of no scenario type, or a
        ``jobs`` that is not an int (``"2"``, ``2.0`` and ``True`` are refused).
    ValueError
        When ``jobs`` is negative or more than 1024 (the command line's ``--jobs`` bound).
    SweepInterrupted
        On Ctrl-C (local runs): no new case starts and the running ones finish; the exception
        (a KeyboardInterrupt, so ``except KeyboardInterrupt`` still stops a script) carries the
        rows of the cases that finished as ``result`` (a DataFrame, or a dict without pandas),
        with ``finished`` and ``case_count``, as ``amfc sweep`` writes those rows and exits 130.
        With a Dask client, Ctrl-C raises Dask's own KeyboardInterrupt, without rows.

    Examples
    --------
    >>> import amfc
    >>> df = amfc.sweep("scenarios/sweep_load_theta.toml", jobs=2)
    >>> df.shape
    (234, 15)
    >>> list(df.columns[:4])
    ['case', 'controller', 'load.coefficient', 'amfc.theta']
    >>> stiff = df[(df.controller == "amfc") & (df["amfc.theta"] >= 300)]
    >>> bool(stiff.ss_error_pct.abs().max() < 1.5), int(df.error.notna().sum())
    (True, 0)

    Keeping the rows of a long sweep stopped with Ctrl-C:

    >>> try:
    ...     df = amfc.sweep("scenarios/sweep_load_theta.toml", jobs=2)
    ... except amfc.SweepInterrupted as stopped:
    ...     df = stopped.result   # the rows of stopped.finished of stopped.case_count cases
    """
    sw = _open(sweep_or_path, overrides)
    jobs = _check_jobs(jobs)
    names = sw.columns
    if client is None:
        try:
            columns = sw.run_cases(range(sw.case_count), jobs)
        except SweepInterrupted as stopped:
            stopped.result = _table(stopped.result, names)
            raise
    else:
        chunks = _chunks(sw.case_count, CHUNKS_PER_THREAD * _client_threads(client))
        futures = [
            client.submit(_run_chunk, sw, chunk, jobs or 1, pure=False) for chunk in chunks
        ]
        parts = client.gather(futures) if futures else [sw.run_cases([], 1)]
        columns = _concatenate(parts, names)
    return _table(columns, names)


def sweep_chunks(
    sweep_or_path: Union[Sweep, str, "os.PathLike[str]"],
    chunk_cases: int = 10_000,
    jobs: int = 0,
    overrides: Optional[Mapping[str, Any]] = None,
) -> Iterator[Any]:
    """Runs a sweep chunk by chunk: the rows of :func:`sweep`, ``chunk_cases`` cases at a time.

    For sweeps too large to hold at once (millions of cases): each chunk's cases are made when
    the chunk runs and its rows are given back as a DataFrame (a dict of arrays without
    pandas), so memory stays that of one chunk, whatever the number of cases. Concatenated, the
    chunks are exactly :func:`sweep`'s table, with the same columns and dtypes in every chunk.

    Parameters
    ----------
    sweep_or_path : Sweep, str or os.PathLike
        A :class:`Sweep`, or the path of a sweep file (read with :meth:`Sweep.from_toml`).
    chunk_cases : int, default 10000
        Cases per chunk, >= 1 (each gives a row per controller).
    jobs : int, default 0
        Threads per chunk: 1 to 1024, or 0 for one per core (as ``amfc sweep --jobs``).
    overrides : dict of str to value, optional
        With a path, keys of the base scenario to change, like ``amfc sweep --set``.

    Yields
    ------
    pandas.DataFrame or dict of str to numpy.ndarray
        The rows of the next ``chunk_cases`` cases (fewer in the last chunk), in case order.

    Raises
    ------
    ValueError
        When ``chunk_cases`` is not >= 1, or ``jobs`` is out of range (as for :func:`sweep`).
    TypeError
        When ``chunk_cases`` or ``jobs`` is not an int.
    SweepInterrupted
        On Ctrl-C: ``result`` holds the rows of the current chunk's finished cases (the chunks
        already yielded are the caller's).

    Examples
    --------
    >>> import amfc
    >>> sizes = [len(c["case"]) for c in amfc.sweep_chunks("scenarios/sweep_load_theta.toml", 50)]
    >>> sizes
    [100, 100, 34]

    Rows to a file as they come:

    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "rows.csv")
    >>> for i, chunk in enumerate(amfc.sweep_chunks("scenarios/sweep_load_theta.toml", 50)):
    ...     chunk.to_csv(path, mode="a", header=i == 0, index=False)
    """
    # Every argument is checked here, at the call (a generator function would check them only
    # at the first next()); the chunks run as they are asked for.
    if isinstance(chunk_cases, bool) or not isinstance(chunk_cases, (int, np.integer)):
        raise TypeError(f"chunk_cases must be an int, not {type(chunk_cases).__name__}")
    if chunk_cases < 1:
        raise ValueError(f"chunk_cases must be >= 1 (got {chunk_cases})")
    sw = _open(sweep_or_path, overrides)
    return _chunk_rows(sw, int(chunk_cases), _check_jobs(jobs))


def _chunk_rows(sw: Sweep, step: int, jobs: int) -> Iterator[Any]:
    """The chunks of :func:`sweep_chunks`, run one at a time as they are asked for."""
    names = sw.columns
    n = sw.case_count
    for start in range(0, n, step):
        try:
            columns = sw.run_cases(range(start, min(start + step, n)), jobs)
        except SweepInterrupted as stopped:
            stopped.result = _table(stopped.result, names)
            raise
        yield _table(columns, names)
