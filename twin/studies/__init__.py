"""Studies: reproducible simulation experiments behind ``twin study NAME``.

``STUDIES`` maps a study name to its module; each module has ``run(trials, out_dir, seed,
...) -> dict`` (writes ``out_dir/NAME.{csv,png,json}``) and ``report(summary) -> str``.
"""

STUDIES = {
    "beta-cautious": "twin.studies.beta_cautious",
    "consistency": "twin.studies.consistency",
    "local-search": "twin.studies.local_search",
    "multistep": "twin.studies.multistep",
    "offline": "twin.studies.offline",
    "placesensors": "twin.studies.placesensors",
    "pursuit": "twin.studies.pursuit",
}
