"""`s3dsg annotate`: annotator accounts, the browser annotator, and what is done with the labels."""

from __future__ import annotations

import os
from collections import Counter
from pathlib import Path

import click

from s3dsg.cli.options import seed_option

# Options of several commands: one declaration, one help text each.
DB = click.option(
    "--db", "db", required=True, type=click.Path(path_type=Path, dir_okay=False), help="The label database."
)
OUT = click.option("--out", required=True, type=click.Path(path_type=Path, dir_okay=False),
                   help="The file to write.")  # fmt: skip
MIN_AGREE = click.option(
    "--min-agree", default=5, show_default=True, type=click.IntRange(1),
    help="Annotators who must agree for a relation to be kept.",
)  # fmt: skip
SCENE = click.option(
    "--scene", "scene_id", help="Only this scene (aggregate needs it where the database holds several)."
)


@click.group(no_args_is_help=True)
def app() -> None:
    """Annotation: label relations in the browser, aggregate the labels, measure agreement."""


def open_store(db: Path, must_exist: bool = True):
    """The label database; commands that only read refuse a path that holds none."""
    from annotate.db.store import LabelStore
    from s3dsg.errors import InputError

    if must_exist and not db.is_file():
        raise InputError(f"{db}: no such label database")
    return LabelStore(db)


@app.command("add-annotators")
@DB
@click.argument("names", nargs=-1, required=True)
@click.option(
    "--tokens-out",
    type=click.Path(path_type=Path, dir_okay=False),
    help="Write 'name token' lines to this file (owner-only) instead of printing them.",
)
def add_annotators(db: Path, names: tuple[str, ...], tokens_out: Path | None) -> None:
    """Create accounts NAME...; each gets a secret token, shown once and stored only hashed."""
    from s3dsg.io import atomic_write_text

    tokens = open_store(db, must_exist=False).add_annotators(list(names))
    lines = "".join(f"{name} {token}\n" for name, token in tokens.items())
    if tokens_out is not None:
        atomic_write_text(tokens_out, lines)
        os.chmod(tokens_out, 0o600)
        click.echo(f"created {len(tokens)} annotators; their tokens are in {tokens_out}")
        return
    click.echo(f"created {len(tokens)} annotators; each token is shown only this once:")
    click.echo(lines, nl=False)


@app.command("serve")
@click.argument("dataset", type=click.Path(path_type=Path, file_okay=False))
@DB
@click.option("--host", default="127.0.0.1", show_default=True, help="Address to bind.")
@click.option("--port", default=8080, show_default=True, type=click.IntRange(1, 65535), help="Port.")
@click.option(
    "--map",
    "graph",
    type=click.Path(path_type=Path, dir_okay=False),
    help="Entities from this graph.json (a `pipeline run` on DATASET: its map's nodes and people) or "
    "map.json (`pipeline map --people` on DATASET: its nodes and the people fused from person detections) "
    "instead of the dataset's ground truth; for captures. The backdrop is then made from DATASET's RGB-D.",
)
@click.option(
    "--backdrop",
    type=click.Choice(["auto", "cloud", "tsdf"]),
    default="auto",
    show_default=True,
    help="What the 3D view shows behind the entities: cloud (the ground-truth point cloud; on a "
    "capture, points fused from its RGB-D), tsdf (a TSDF mesh integrated from the RGB-D frames), auto "
    "(the ground-truth cloud where the dataset has one, else the TSDF mesh).",
)
@click.option("--tsdf-voxel", type=click.FloatRange(0.01, 0.2), help="TSDF voxel edge in metres [0.03].")
@click.option("--tsdf-stride", type=click.IntRange(1), help="Integrate every k-th frame into the TSDF [1].")
@click.option(
    "--backdrop-cache",
    type=click.Path(path_type=Path, file_okay=False),
    help="Where TSDF meshes are kept, so a restart does not integrate again "
    "[$XDG_CACHE_HOME/s3dsg/backdrops, i.e. ~/.cache/s3dsg/backdrops].",
)
def serve(
    dataset: Path, db: Path, host: str, port: int, graph: Path | None, backdrop: str,
    tsdf_voxel: float | None, tsdf_stride: int | None, backdrop_cache: Path | None,
) -> None:  # fmt: skip
    """Serve the browser annotator for the scene in DATASET (native layout)."""
    from annotate.annotation_scene import load_scene
    from annotate.reconstruction import TsdfOptions, default_cache_dir
    from s3dsg.errors import InputError

    tsdf = None
    if tsdf_voxel is not None or tsdf_stride is not None:
        given = {"voxel": tsdf_voxel, "stride": tsdf_stride}
        tsdf = TsdfOptions(**{k: v for k, v in given.items() if v is not None})
    store = open_store(db, must_exist=False)
    if not store.annotator_names():
        raise InputError(f"{db}: no annotators yet; add some with `s3dsg annotate add-annotators`")
    # bad input fails before a port is bound
    cache = backdrop_cache or default_cache_dir()
    scene = load_scene(dataset, graph=graph, backdrop=backdrop, tsdf=tsdf, cache_dir=cache,
                       log=lambda message: click.echo(message, err=True))  # fmt: skip
    from annotate.app import serve_annotator  # viser loads only once the input is good

    if host not in ("127.0.0.1", "localhost", "::1"):
        click.echo(
            f"warning: serving on {host} over plain HTTP: tokens and labels cross the network unencrypted; "
            "prefer an SSH tunnel or a TLS proxy in front of 127.0.0.1",
            err=True,
        )
    server = serve_annotator(scene, store, host=host, port=port, block=False)
    # viser takes the next free port when `port` is busy: print the one it bound
    people = f"{len(scene.humans)} {'person' if len(scene.humans) == 1 else 'people'}"
    server.run_until_interrupted(
        ready=lambda: click.echo(f"annotating {scene.scene_id} ({people}) at {server.url}; Ctrl-C stops")
    )


@app.command("aggregate")
@DB
@OUT
@MIN_AGREE
@SCENE
def aggregate_labels(db: Path, out: Path, min_agree: int, scene_id: str | None) -> None:
    """Keep the relations at least MIN-AGREE annotators gave, in the generator's relationships.json format."""
    from annotate.analysis.aggregate import aggregate
    from s3dsg.io import write_model

    store = open_store(db)
    scene_id = pick_scene(store, scene_id)
    result = aggregate(
        store.all_labels(scene_id), {scene_id: store.scene_table(scene_id)}, min_agree=min_agree
    )
    write_model(out, result.files[scene_id])
    click.echo(f"wrote {len(result.files[scene_id].relationships)} relations of {scene_id} to {out}")
    click.echo(result.report())


@app.command("agreement")
@DB
@MIN_AGREE
@click.option(
    "--heatmap",
    type=click.Path(path_type=Path, dir_okay=False),
    help="Where to save the pairwise heat map (default: next to the database).",
)
@SCENE
def agreement_stats(db: Path, min_agree: int, heatmap: Path | None, scene_id: str | None) -> None:
    """Krippendorff's alpha, Fleiss' kappa, pairwise and consensus agreement."""
    from annotate.analysis.agreement import agreement, save_heatmap

    store = open_store(db)
    if scene_id is not None:
        store.scene_table(scene_id)  # names an unknown scene
    report = agreement(store.all_labels(scene_id), min_agree=min_agree)
    click.echo(report.table())
    heatmap = heatmap or db.with_name(db.stem + ".agreement.png")
    save_heatmap(report, heatmap)
    click.echo(f"heat map: {heatmap}")


@app.command("export")
@DB
@OUT
@click.option("--format", "fmt", type=click.Choice(["jsonl", "csv"]), help="Default: from --out's suffix.")
@click.option("--audit", is_flag=True, help="Every event (adds, edits, deletes, undos), not the live labels.")
def export_labels(db: Path, out: Path, fmt: str | None, audit: bool) -> None:
    """Write the raw labels (or the audit trail) as JSON Lines or CSV."""
    from annotate.db.export import export_rows
    from annotate.db.store import Event, Label
    from s3dsg.errors import InputError

    fmt = fmt or out.suffix.lstrip(".").lower()
    if fmt not in ("jsonl", "csv"):
        raise InputError(f"{out}: cannot tell the format from the suffix; pass --format jsonl or csv")
    store = open_store(db)
    rows, model = (store.events(), Event) if audit else (store.all_labels(), Label)
    export_rows(rows, model, out, fmt)
    click.echo(f"wrote {len(rows)} {'events' if audit else 'labels'} to {out}")


@app.command("simulate")
@click.argument("dataset", type=click.Path(path_type=Path, file_okay=False))
@DB
@click.option("--annotators", default=9, show_default=True, type=click.IntRange(1, 99), help="How many.")
@seed_option("The one seed of every simulated choice.", required=True)
@click.option("--noise", default=0.0, show_default=True, type=click.FloatRange(0.0, 1.0), help="Error rate.")
@click.option(
    "--map",
    "graph",
    type=click.Path(path_type=Path, dir_okay=False),
    help="Entities from this graph.json or map.json (`pipeline map --people`), as `serve --map` shows "
    "them (a capture).",
)
@click.option(
    "--truth",
    type=click.Path(path_type=Path, dir_okay=False),
    help="The relations to simulate, naming the entities shown [default: DATASET's relationships.json].",
)
def simulate_annotators(
    dataset: Path, db: Path, annotators: int, seed: int, noise: float, graph: Path | None, truth: Path | None
) -> None:
    """Label DATASET's ground truth with simulated annotators, through the same store as the web app."""
    from annotate.annotation_scene import load_scene
    from annotate.simulate import simulate
    from s3dsg.errors import InputError
    from s3dsg.io import read_model
    from s3dsg.relations import RelationshipsFile

    scene = load_scene(dataset, with_points=False, graph=graph)
    if truth is not None:
        scene.ground_truth = read_model(truth, RelationshipsFile).relationships
        unknown = sorted(
            {e for r in scene.ground_truth for e in (r.subject, r.object)} - {e.id for e in scene.entities}
        )
        if unknown:
            raise InputError(f"{truth}: names {', '.join(unknown[:5])}, not entities of the scene shown")
    report = simulate(open_store(db, must_exist=False), scene, annotators=annotators, seed=seed, noise=noise)
    click.echo(report.summary())


@app.command("progress")
@DB
def progress(db: Path) -> None:
    """Each annotator's labels and people done, per scene."""
    rows = open_store(db).progress()
    if not rows:
        click.echo("no annotators or scenes yet")
        return
    click.echo(f"{'annotator':16} {'scene':28} {'labels':>6}  people done")
    for name, scene, labels, done, people in rows:
        click.echo(f"{name:16} {scene:28} {labels:6d}  {done} of {people}")


@app.command("standardize")
@click.argument("labels", type=click.Path(path_type=Path))
@OUT
def standardize_labels(labels: Path, out: Path) -> None:
    """Canonicalise each phrase in LABELS (JSON Lines of annotator, scene, subject, object, phrase)."""
    from annotate.analysis.labels import read_labels, standardize, write_labels

    result = standardize(read_labels(labels))
    write_labels(out, result)
    click.echo(f"wrote {len(result)} labels to {out}")
    for frame, n in sorted(Counter(label.frame for label in result).items(), key=lambda kv: (-kv[1], kv[0])):
        click.echo(f"  {frame:24} {n}")


def pick_scene(store, scene_id: str | None) -> str:
    """The scene asked for, or the database's only one."""
    from s3dsg.errors import InputError

    scenes = store.scene_ids()
    if scene_id is not None:
        store.scene_table(scene_id)  # names an unknown scene
        return scene_id
    if len(scenes) != 1:
        listed = ", ".join(scenes) or "none"
        raise InputError(f"the database holds {len(scenes)} scenes ({listed}); pick one with --scene")
    return scenes[0]
