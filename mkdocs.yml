site_name: rotvision-rig
site_description: Validation rig for rotational-vision pin localisation — the manual
docs_dir: docs

theme:
  name: readthedocs
  navigation_depth: 3

markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
  - admonition
  - def_list
  - attr_list

# every link and anchor must resolve: `mkdocs build --strict` fails on any that does not
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Overview: index.md
  - Architecture: architecture.md
  - Frames and conventions: conventions.md
  - Specs (component and rig TOML): specs.md
  - Dataset format: dataset-format.md
  - The pipeline under test: pipeline.md
  - Commands:
      - All commands: commands/index.md
      - simulate: commands/simulate.md
      - demo: commands/demo.md
      - info: commands/info.md
      - mesh: commands/mesh.md
      - render: commands/render.md
      - check-render: commands/check-render.md
      - occlusion: commands/occlusion.md
      - experiment: commands/experiment.md
      - bench: commands/bench.md
      - estimate: commands/estimate.md
      - score: commands/score.md
      - validate: commands/validate.md
      - check-edges: commands/check-edges.md
      - envelope-study: commands/envelope-study.md
      - sweep: commands/sweep.md
      - budget: commands/budget.md
      - report: commands/report.md
      - regress: commands/regress.md
      - part: commands/part.md
      - import: commands/import.md
  - "Tutorial: validate your own part": tutorial.md
  - Reliability: reliability.md
  - Mutation testing: mutation.md
  - Reproducing the figures: reproduce.md
  - Benchmarks: benchmarks.md
  - "Validation: the ideal rig against the hardware": validation.md
