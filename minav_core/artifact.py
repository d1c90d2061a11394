"""The artifact's encoder: shipped inside it, loaded from it on any machine, refused when different.

config.json's "encoder" (the encoder's `info`, as the embeddings were made) names it and records
its sha256 (encoders/digest.py): a directory or hub encoder by its files (`files`: name ->
sha256, and `sha256` over them), a built-in by what rebuilds it exactly (id, revision, seed) and
the sha256 of the weights that rebuilds. Shipping (`bundle_encoder`, the ship stage) copies a
directory or hub encoder's files into the artifact's `encoder/` folder and records it there
(`bundle`); checkpoints stay without. `artifact_encoder` loads the encoder an artifact names:
its own folder, else the id (a built-in, the installed package's shipped encoder, a hub id in
the local cache), and refuses one whose sha256 differs, in one line naming both.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from minav_core.checkpoint import CheckpointError, read_config, write_config
from minav_core.config import EncodeConfig
from minav_core.encoders import FrameEncoder, load_encoder
from minav_core.encoders.digest import combined_digest, differing, file_digests

BUNDLE = "encoder"  # the shipped artifact's encoder folder


def encoder_config(info: dict, *, model: str | None = None, device: str = "auto",
                   precision: str | None = None, batch_size: int = 128) -> EncodeConfig:
    """The EncodeConfig that rebuilds the encoder described by an info dict (`FrameEncoder.info`).

    `model` overrides where the weights are (a local copy of a directory-based encoder);
    precision defaults to the one the embeddings were made with. `info` is a validated
    config.json's (artifact_config.EncoderRecord: every key present; seed: builtins only)."""
    return EncodeConfig(model=model or info["id"], revision=info["revision"] if model is None else None,
                        feature=info["feature"], grid=info["grid"], input_height=info["input_height"],
                        input_width=info["input_width"], ssd_crop=info["ssd_crop"], seed=info.get("seed") or 0,
                        device=device, batch_size=batch_size, precision=precision or info["precision"])


def _short(digest: str | None) -> str:
    return "none" if digest is None else digest[:16]


def first_difference(folder: Path, found: dict[str, str], expected: dict[str, str]) -> str | None:
    """'<folder>/<file>: ...' for the first file that is missing, extra or different; None if all match."""
    names = differing(found, expected)
    if not names:
        return None
    path = folder / names[0]
    if names[0] not in found:
        return f"{path}: missing (expected sha256 {_short(expected[names[0]])})"
    if names[0] not in expected:
        return f"{path}: not a file of the encoder the policy was trained on ({', '.join(sorted(expected))})"
    return f"{path}: sha256 {_short(found[names[0]])}, expected {_short(expected[names[0]])}"


def bundle_encoder(checkpoint: Path, artifact: Path) -> None:
    """Copy the encoder of `checkpoint` (a directory or hub encoder) into `artifact/encoder/` and
    record it in the artifact's config.json; built-in encoders (rebuilt from id, revision and
    seed) and checkpoints without an encoder record leave the artifact as it is."""
    from minav_core.encoders.hf import model_dir

    config = read_config(checkpoint)
    info = config["encoder"] or {}  # null: a state-mode policy, no encoder
    if info.get("kind") != "transformers":
        return
    if info.get("bundle"):  # shipped already: it carries its encoder (checked here)
        bundled_source(checkpoint, info)
        return
    source = model_dir(info["id"], info["revision"])
    if source is None:
        raise CheckpointError(f"{checkpoint}: cannot ship its encoder '{info['id']}': no such directory here and not "
                              "in the hub cache (config.json encoder.id)")
    files = file_digests(source)
    problem = first_difference(source, files, info["files"])
    if problem:
        raise CheckpointError(f"{problem}: not the encoder {checkpoint} was trained on (config.json encoder.files); "
                              "re-run encode onward, or restore that encoder")
    target = Path(artifact) / BUNDLE
    target.mkdir()
    for name in files:
        shutil.copyfile(source / name, target / name)
    write_config(artifact, {**config, "encoder": {**info, "files": files, "sha256": combined_digest(files), "bundle": BUNDLE}})


def bundled_source(policy_dir: Path, info: dict) -> str:
    """The artifact's own encoder folder, checked file by file against config.json before loading."""
    folder = Path(policy_dir) / info["bundle"]
    expected = info["files"]
    if not folder.is_dir():
        raise CheckpointError(f"{folder}: not found; the artifact ships its encoder there ({', '.join(sorted(expected))}): "
                              "fetch the artifact again")
    problem = first_difference(folder, file_digests(folder), expected)
    if problem:
        raise CheckpointError(f"{problem} (config.json encoder.files): the artifact's encoder was changed or damaged; "
                              "fetch the artifact again")
    return str(folder)


def check_encoder(policy_dir: Path, info: dict, encoder: FrameEncoder) -> None:
    """Refuse an encoder whose sha256 is not the one config.json records."""
    expected, found = info["sha256"], encoder.info.get("sha256")
    if found == expected:
        return
    names = differing(encoder.info.get("files") or {}, info.get("files") or {})
    where = f", differing in {', '.join(names)}" if names and "files" in encoder.info and "files" in info else ""
    raise CheckpointError(f"{policy_dir}: encoder '{encoder.info.get('id')}' has sha256 {_short(found)}, the artifact "
                          f"expects {_short(expected)} ('{info['id']}', config.json encoder.sha256{where})")


def artifact_encoder(policy_dir: str | Path, info: dict, *, model: str | None = None,
                     device: str = "auto") -> FrameEncoder:
    """The encoder an artifact was trained on: `model` when given (another copy of it), else its
    own encoder folder, else its id; refused unless its sha256 is the recorded one."""
    if model is None and info.get("bundle"):
        model = bundled_source(Path(policy_dir), info)
    encoder = load_encoder(encoder_config(info, model=model, device=device))
    check_encoder(Path(policy_dir), info, encoder)
    return encoder
