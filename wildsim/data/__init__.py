"""Real animal tracks: Movebank ingestion, GPS replay and fitting movement models to data.

  wildsim.data.movebank  read a Movebank CSV, project, segment, split, cache (``python -m wildsim.data.ingest``)
  wildsim.data.replay    processed episodes as the ``replay`` animal model (registered in ``wildsim.task.animals``)
  wildsim.data.tracks    step statistics (speed, turning angle, tortuosity) and the paper's fit scores
  wildsim.data.fit       the CRW / EE / POI / LPOI fit and its report (``python -m wildsim.data.fit``)
  wildsim.data.bench     ingest and fit timings (``python -m wildsim.data.bench``)
"""

from __future__ import annotations


class DataError(ValueError):
    """Bad track data or a bad processed folder; the message names the file, and the line or column."""
