"""benchbin's built-in policy plugins (import name ``benchbin_policies``), registered through the same
``benchbin.policies`` entry points a third-party package uses. One folder per policy."""
