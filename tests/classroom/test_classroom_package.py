"""The classroom package stays pure: importing it loads no viser and opens no socket."""

from __future__ import annotations

import subprocess
import sys


def test_no_viser_and_no_network_on_import() -> None:
    """Importing every classroom module (and drawing a QR code) loads no viser module and
    creates no socket."""
    code = (
        "import sys\n"
        "def refuse(event, args):\n"
        "    if event.startswith('socket.'):\n"
        "        raise AssertionError(f'network use: {event} {args}')\n"
        "sys.addaudithook(refuse)\n"
        "import robolab.classroom, robolab.classroom.qr, robolab.classroom.cli\n"
        "import robolab.classroom.bench\n"
        "robolab.classroom.qr.qr_svg('http://127.0.0.1:8080/')\n"
        "robolab.classroom.qr.qr_terminal('http://127.0.0.1:8080/')\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'viser'))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True
    )
    assert out.stdout == "[]\n"
