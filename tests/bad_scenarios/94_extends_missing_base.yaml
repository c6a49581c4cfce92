extends: nowhere/base.yaml
name: bad
