# An example GitHub Actions workflow: the lab's own scripts against `gonio serve` on the
# simulated rig, with faults on. Copy to .github/workflows/ in your repository; replace the
# last step with your scripts (they talk to $GONIO_URL with $GONIO_API_KEY, as on the rig).
name: scripts against the simulated rig
on: [push, pull_request]

jobs:
  simulated-rig:
    runs-on: ubuntu-latest
    timeout-minutes: 20
    env:
      GONIO_URL: http://127.0.0.1:8000
      GONIO_API_KEY: ci-admin-key-0123456789abcdef   # any key ≥ the minimum length
      GONIO_ADMIN_KEY: ci-admin-key-0123456789abcdef
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: install gonio
        run: pip install "gonio @ git+https://example.org/your-lab/gonio.git"  # or a path
      - name: start gonio serve with faults
        run: |
          gonio serve --port 8000 --data-dir "$RUNNER_TEMP/gonio" \
            --rig examples/ci/rig-faults.yaml > "$RUNNER_TEMP/serve.log" 2>&1 &
      - name: the lab's scripts (here: the example check)
        run: python examples/ci/check_scans.py --faults examples/ci/faults.json --scans 2
      - name: service log
        if: always()
        run: cat "$RUNNER_TEMP/serve.log"
