"""What other libraries print that tells a user of this project nothing, silenced here and only
here (``ehil`` calls ``quiet`` on import). The project's own warnings are fixed at their cause,
never silenced."""

from __future__ import annotations

import logging
import warnings


class _NoTips(logging.Filter):
    """Lightning's advertisements ("💡 Tip: ... try installing litlogger / litmodels") on every training."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith("💡 Tip")


def quiet() -> None:
    logging.getLogger("lightning.pytorch.utilities.rank_zero").addFilter(_NoTips())
    # Lightning 2.6 calls torch's LeafSpec(), which torch 2.13 deprecates: Lightning's to fix, on every training.
    warnings.filterwarnings("ignore", message=r"`isinstance\(treespec, LeafSpec\)` is deprecated")
