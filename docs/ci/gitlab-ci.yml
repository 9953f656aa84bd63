# .gitlab-ci.yml
analyse-logs:
  image: python:3.11
  variables:
    PIP_CACHE_DIR: "$CI_PROJECT_DIR/.cache/pip"
  cache:
    - key:
        files: [docs/ci/constraints.txt]
      paths: [.cache/pip]            # the wheels, between jobs
    - key: ballbot-reports
      paths: [reports/ci]            # the output tree: unchanged logs are not re-run
      when: always                   # saved after a red run too
  script:
    - pip install . -c docs/ci/constraints.txt
    - ballbot run pipelines/demo.toml --out reports/ci --workers 2
  artifacts:
    when: always
    paths: [reports/ci]              # the pages to read, not the tables:
    exclude: ["reports/ci/**/*.parquet"]
    reports:
      junit: reports/ci/junit.xml
