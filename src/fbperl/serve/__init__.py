"""`fbperl serve RUN`: a local web playground for one trained run.

    from fbperl.serve import create_app
    app = create_app("runs/maze")          # FastAPI app; uvicorn.run(app, host="127.0.0.1")

The run's model and each known task's z are loaded once (:mod:`fbperl.serve.session`); every
request rolls the policy out in a fresh, seeded environment (:mod:`fbperl.serve.rollouts`), one
at a time (:mod:`fbperl.serve.gate`). Nothing is ever written into the run folder.
"""

from __future__ import annotations


def create_app(run_dir, **options):
    """Build the FastAPI app for ``run_dir`` (imports the ``serve`` extra only when called)."""
    from fbperl.serve.app import create_app as _create_app

    return _create_app(run_dir, **options)


__all__ = ["create_app"]
