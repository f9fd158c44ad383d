"""The bits of a CAN frame's ``flags`` column, named once for the compiled readers and the columns."""

from __future__ import annotations

__all__ = ["FLAG_BRS", "FLAG_ERROR", "FLAG_ESI", "FLAG_EXTENDED", "FLAG_FD", "FLAG_REMOTE"]

FLAG_FD = 1  # CAN FD frame
FLAG_BRS = 2  # bit-rate switch (FD)
FLAG_ESI = 4  # error state indicator (FD)
FLAG_REMOTE = 8  # remote transmission request
FLAG_ERROR = 16  # error frame
FLAG_EXTENDED = 32  # 29-bit identifier
