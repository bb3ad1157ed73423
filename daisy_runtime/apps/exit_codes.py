"""`daisy-run`'s exit statuses."""

EXIT_OK = 0
EXIT_CHECK_FAILED = 1  # a start-up check failed: nothing was commanded
EXIT_BAD_CONFIG = 2  # bad configuration or arguments
