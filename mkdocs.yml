site_name: jaxbez
site_description: Spatially deconflicted Bézier flight paths for many UAVs, batched in JAX
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false
              returns_multiple_items: false
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
not_in_nav: |
  /results/report.md
  /devnotes.md
  /devnotes-solver.md
  /devnotes-benchmarks.md
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Guide:
      - The problem and the presets: problem.md
      - Bézier curves: bezier.md
      - Distances: distance.md
      - The solver: solver.md
      - Fleets and temporal separation: fleets.md
      - Differentiating the optimum: differentiation.md
      - Sweeps: sweeps.md
      - Testing against a reference: testing.md
      - Figures: plotting.md
      - 'Flying the paths: dynamics, wind, flight': dynamics.md
      - Verifier and reference solver: reference.md
  - Results:
      - The paper's experiment: results.md
      - Benchmarks: benchmarks.md
  - Architecture: architecture.md
  - API reference:
      - jaxbez: api/jaxbez.md
      - jaxbez.scenarios: api/scenarios.md
      - jaxbez.bezier: api/bezier.md
      - jaxbez.distance: api/distance.md
      - jaxbez.problem: api/problem.md
      - jaxbez.solver: api/solver.md
      - Solver options: generated/options.md
      - jaxbez.arrival: api/arrival.md
      - jaxbez.verify, airframe and reference: api/verify.md
      - jaxbez.analysis and feasibility: api/analysis.md
      - jaxbez.sweep: api/sweep.md
      - jaxbez.tables and testing: api/tables.md
      - jaxbez.plotting: api/plotting.md
      - jaxbez.dynamics: api/dynamics.md
