backend: csv
init_timeout_s: 30.0
