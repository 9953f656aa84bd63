# .github/workflows/logs.yml
name: ballbot logs
on: [push, workflow_dispatch]
permissions:
  contents: read
  checks: write            # the JUnit report action publishes a check run
jobs:
  analyse:
    runs-on: ubuntu-latest
    timeout-minutes: 60
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip                               # the wheels, between jobs
          cache-dependency-path: docs/ci/constraints.txt
      - run: pip install . -c docs/ci/constraints.txt
      # the output tree is the cache: restored before the run, saved after it even
      # when a check or a log failed (a red run's finished tasks are kept too)
      - uses: actions/cache/restore@v4
        with:
          path: reports/ci
          key: ballbot-${{ hashFiles('docs/ci/constraints.txt') }}-${{ github.run_id }}
          restore-keys: ballbot-${{ hashFiles('docs/ci/constraints.txt') }}-
      - run: ballbot run pipelines/demo.toml --out reports/ci --workers 2
      - uses: actions/cache/save@v4
        if: always()
        with:
          path: reports/ci
          key: ballbot-${{ hashFiles('docs/ci/constraints.txt') }}-${{ github.run_id }}
      - uses: actions/upload-artifact@v4     # the pages to read, not the tables
        if: always()
        with:
          name: ballbot-index
          path: |
            reports/ci
            !reports/ci/**/*.parquet
      - uses: mikepenz/action-junit-report@v4
        if: always()
        with:
          report_paths: reports/ci/junit.xml
