site_name: ex2-gym
site_description: Explore and Explain (eX², Bigazzi et al., ICPR 2020) as a Gymnasium benchmark
docs_dir: docs
site_dir: site
use_directory_urls: false  # the built site works from file:// as well as from a server
strict: true
theme:
  name: material
  features: [navigation.sections, content.code.copy]
  palette: {primary: indigo}
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - tables
  - toc: {permalink: true}
  - admonition
  - pymdownx.superfences
  - pymdownx.snippets: {base_path: ["."], check_paths: true}
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The environment: environment.md
  - Scenes and datasets: scenes.md
  - The benchmark: benchmark.md
  - Speech and Table II: speech.md
  - Explaining the house (Table III): house.md
  - Captioners: captioners.md
  - Training the baselines: training.md
  - Submissions: submissions.md
  - Leaderboard: leaderboard.md
  - Reproducing the board: reproducing.md
  - Scaling out: scaling.md
  - Performance: performance.md
  - Results and findings: results.md
  - Command reference: commands.md
  - API reference: api.md
  - Developing ex2-gym: development.md
