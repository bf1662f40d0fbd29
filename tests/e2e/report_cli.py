"""What the report tests share: ``benchbin report RUN... --json`` through the in-process CLI."""

import json


def report_json(cli, *args):
    """The ``--json`` payload of ``benchbin report`` on ``args`` (300 bootstrap draws); the command must succeed."""
    code, out, err = cli("report", *args, "--json", "--bootstrap", 300)
    assert code == 0, err
    return json.loads(out)
