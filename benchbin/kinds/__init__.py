"""Protocol kinds: what ``benchbin run`` does with a protocol (trials, a dataset, training, a
classification), each a plugin of the ``benchbin.kinds`` registry with its check, run and report."""
