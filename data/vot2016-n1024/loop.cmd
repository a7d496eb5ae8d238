./run_frozen4.sh sweep broad.toml --adaptive --rate-floor 1e-6 --budget-cpu 28800 --dx 0.25 --target-err 0.05 --strain-min 1 --strain-max 10 --workers 2 --no-progress
