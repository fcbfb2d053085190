# Open Job Description job template: one `croquis batch` manifest fanned
# out over Shards tasks, each running every Shards-th job (`--shard K/N`).
# The union of the shards' outputs is byte-identical to one run on the same
# backend. Runs on AWS Deadline Cloud, or locally with `openjd run`
# (docs/farm.md).
specificationVersion: jobtemplate-2023-09
name: Croquis batch re-animation
description: Re-animates the clips of a croquis batch manifest, one task per shard.
parameterDefinitions:
  - name: Manifest
    type: PATH
    objectType: FILE
    dataFlow: IN
    description: The batch manifest (.toml or .json; docs/batch.md).
  - name: OutDir
    type: PATH
    objectType: DIRECTORY
    dataFlow: OUT
    description: Output folder shared by every task.
  - name: Shards
    type: INT
    default: 3
    minValue: 1
    maxValue: 10000
    description: Number of tasks the jobs are spread over.
  - name: Croquis
    type: STRING
    default: croquis
    description: The croquis executable on the worker (a name on PATH or a full path).
  - name: Backend
    type: STRING
    default: cpu
    allowedValues: [cpu, cpu-seq, cpu-rayon, vulkan]
    description: Kernel backend; keep it the same across tasks for byte-identical shards.
steps:
  - name: Batch
    parameterSpace:
      taskParameterDefinitions:
        - name: Shard
          type: INT
          range: "1-{{Param.Shards}}"
    script:
      actions:
        onRun:
          command: "{{Param.Croquis}}"
          args:
            - "--backend"
            - "{{Param.Backend}}"
            - "batch"
            - "{{Param.Manifest}}"
            - "--out"
            - "{{Param.OutDir}}"
            - "--shard"
            - "{{Task.Param.Shard}}/{{Param.Shards}}"
            - "--resume"
            - "--progress"
            - "jsonl"
