"""The physical-rig side of benchbin: ``benchbin rig serve`` and what it is made of.

    wire.py        the versioned wire protocol: endpoints, schemas, the observation bundle
    workspace.py   the workspace box a grasp's motion must stay in (client and server check it)
    auth.py        tokens (constant-time comparison) and the bind/TLS rules
    driver.py      the driver interface a cell implements (and ArmDriver, built from arm primitives)
    drivers/       shipped drivers: sim (a simulator behind the wire) and replay (recorded images)
    console.py     operator prompts: heap confirmation, outcome labels
    state.py       the server's fsync'd journal (current trial, answers by execute id)
    service.py     what the endpoints do: one trial and one motion at a time, idempotent by id
    server.py      HTTP: routing, auth, request limits, TLS

The client is the ``rig`` backend (``benchbin/backends/rig``).
"""
