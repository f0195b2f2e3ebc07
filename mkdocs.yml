# Documentation site: the pages in docs/ and an API reference generated from the docstrings
# (docs/api/). Build: pip install -e ".[dev]" && mkdocs build --strict
# (tests/test_docs_build.py runs it; a warning, e.g. a docstring naming a parameter the
# function lacks, a broken cross-reference or link, fails the build).
site_name: jaxbasin
site_description: Basins of attraction of hybrid systems from batched tabular RL (after Peeters 2009)
docs_dir: docs
site_dir: build/site  # build/ is git-ignored
strict: true
nav:
  - Home: README.md
  - Architecture: architecture.md
  - Hybrid systems: hybrid_systems.md
  - Systems: systems.md
  - Decision tasks: tasks.md
  - Learning and basins: learning.md
  - M-tables: mtables.md
  - Multi-surface ball: multi_surface_ball.md
  - Time-stepping: timestepping.md
  - Transition tables: transitions.md
  - Tasks on a cluster: cluster.md
  - Three-contact compass walker: compass_contact.md
  - Multilink walkers: multilink.md
  - Balance as contact modes: balance.md
  - Viability kernels (vibly): viability.md
  - RL environments and deep RL: envs.md
  - API reference:
      - api/index.md
      - Core: api/core.md
      - Cluster: api/cluster.md
      - Mechanics: api/mechanics.md
      - Simulate: api/simulate.md
      - Decision tasks: api/tasks.md
      - Learn: api/learn.md
      - Basins: api/basins.md
      - Transitions: api/transitions.md
      - Baselines: api/baselines.md
      - Balance: api/balance.md
      - Plots: api/plots.md
      - Problems: api/problems.md
      - Environments: api/envs.md
      - Systems: api/systems.md
      - Command line: api/cli.md
validation:
  omitted_files: info  # a page not in the nav is still built and linked to
  absolute_links: warn
  unrecognized_links: warn
  # The pages read right on GitHub and on the site: no link leaves docs/ (RESULTS.md is
  # named, not linked), and where GitHub's heading slug differs from the site's ("--h-max"
  # keeps both hyphens there) the heading carries an <a id> with GitHub's slug. So a
  # missing page or anchor fails --strict.
  links:
    not_found: warn
    anchors: warn
theme:
  name: mkdocs
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              # Parameter types live in the signatures, and the pytree dataclasses
              # (jaxbasin.core.pytree) document their fields under "Args:", which griffe does not
              # see as __init__ parameters.
              warn_missing_types: false
              warn_unknown_params: false
            show_submodules: true
            members_order: source
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            filters: ["!^_"]
            show_if_no_docstring: false
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
