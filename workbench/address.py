"""Where the workbench's browser views are served unless told otherwise.

Every view (teach, correct, a watched collection) binds loopback on one port by default, so a
bookmark keeps working and nothing is reachable from another machine unless asked for.
"""

from __future__ import annotations

VIEW_HOST = "127.0.0.1"
VIEW_PORT = 8080
