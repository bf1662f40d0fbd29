"""Trial replays: a rerun recording (``.rrd``) per trial, written while it runs and opened with
``benchbin view``. ``files`` names and finds them, ``recorder`` writes one (rerun-sdk, the
``record`` extra), ``task`` is the executor task that records a trial, ``view`` opens one."""
