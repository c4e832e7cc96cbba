# GitHub Actions workflow for a ground-station project tested against vfc (docs/testing.md, section 10).
# Copy to .github/workflows/test.yml in your repository.
name: ground-station tests
on: [push, pull_request]
jobs:
  test:
    runs-on: ubuntu-latest
    timeout-minutes: 30
    strategy:
      matrix:
        python-version: ["3.10", "3.12"]
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: ${{ matrix.python-version }}
      - name: Install
        run: |
          python -m pip install --upgrade pip
          python -m pip install "vfc[testing]" matplotlib   # or a wheel / git URL of vfc
          python -m pip install -e .
      - name: Test against a simulated vehicle
        run: python -m pytest -n auto --vfc-speedup 10 --basetemp="${{ runner.temp }}/pytest"
      - name: Keep the failed tests' flight logs
        if: failure()
        uses: actions/upload-artifact@v4
        with:
          name: vfc-logs-${{ matrix.python-version }}
          path: |
            ${{ runner.temp }}/pytest/**/*.mcap
            ${{ runner.temp }}/pytest/**/*.png
