"""Wire formats between benchbin and processes it does not own: ``policy_pipe`` (the versioned
stdin/stdout protocol of out-of-process policies), ``child`` (a child process spoken to in frames,
with deadlines) and ``pipe_client`` (the stdlib-only reference client a user copies, whose ``serve`` is the one
request loop of every pipe child: benchbin's test and benchmark children call it with their handlers)."""
