site_name: uavsearch
site_description: Multi-UAV cooperative search after Yang, Minai and Polycarpou (2007), flown by JSBSim aircraft
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            show_submodules: true
            docstring_style: google
            show_root_heading: true
            heading_level: 2
            members_order: source

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Guides:
      - Scenarios and run folders: scenarios.md
      - Search a real area: places.md
      - Flyability and validation: flyability.md
      - Limited communication: communication.md
      - Experiments and the benchmark suite: experiments.md
      - The PettingZoo environment: env.md
      - Plug-in strategies: plugins.md
  - The model:
      - Overview: model/index.md
      - The cellular world: model/world.md
      - Timing: model/timing.md
      - Sensing and rewards: model/rewards.md
      - The predictor and learning modes: model/learning.md
      - Analysis: model/analysis.md
      - Baselines and other strategies: model/baselines.md
      - The flight coupling: model/flight.md
      - Frames: model/frames.md
      - Communication: model/communication.md
      - Places and probability of success: model/places.md
      - Agents in the environment: model/agents.md
  - How it works: architecture.md
  - Results: results.md
  - Development: development.md
  - API reference:
      - planner: api/planner.md
      - flight: api/flight.md
      - bridge: api/bridge.md
