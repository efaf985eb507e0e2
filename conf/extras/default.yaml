# Conveniences around the task (lightning-hydra-template's extras).
print_config: true       # the resolved config as a tree at the start (rank zero only)
ignore_warnings: false   # silence Python warnings
