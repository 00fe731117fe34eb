# The documentation site: `mkdocs build --strict` (CI runs it before the tests; `pip install -e ".[docs]"`).
# Pages are the markdown files under docs/; the API reference is generated from the docstrings by mkdocstrings.
# Nothing here fetches from the network: mkdocs' built-in theme and local plugins only.
site_name: areapo_torchrl
site_description: AR-EAPO as TorchRL components for the RealAIGym acrobot and pendubot (AI Olympics, ICRA 2025)
docs_dir: docs
site_dir: build/site
theme:
  name: mkdocs
  navigation_depth: 3
nav:
  - Home: index.md
  - Guide:
      - Environment and transforms: environment.md
      - Objectives: objectives.md
      - Average-reward GAE in torchrl PPO: ar_gae_ppo.md
      - Evaluation: evaluation.md
      - Hardware stage: hardware_stage.md
      - Training: training.md
      - Results and ablations: results.md
      - Benchmarks: benchmarks.md
      - Environment speed: env_speed.md
      - Distributed: distributed.md
      - Leaderboard: leaderboard.md
      - Development: development.md
  - Background:
      - The AR-EAPO algorithm: algorithm.md
      - RealAIGym and the ICRA 2025 protocol: realaigym.md
  - API reference:
      - envs: api/envs.md
      - transforms: api/transforms.md
      - objectives: api/objectives.md
      - modules: api/modules.md
      - evaluation: api/evaluation.md
      - training: api/training.md
      - export: api/export.md
      - checkpoint, robots, kinematics, distributed, compile_once: api/core.md
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
  - admonition
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_submodules: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            docstring_options:
              # docstrings document related parameters together ("in_key, out_key: ...")
              warn_unknown_params: false
              warn_missing_types: false
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn         # a link to a heading that does not exist fails the strict build
    absolute_links: info
    unrecognized_links: info
