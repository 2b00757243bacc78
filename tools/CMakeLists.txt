# The biosph command line arrives with the case-file/CLI issue. tools/ holds the quick-start
# script (quickstart.sh) and the benchmark table (bench_table.py) meanwhile.
