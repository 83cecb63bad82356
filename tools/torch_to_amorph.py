#!/usr/bin/python3
"""Convert a PyTorch state_dict of the AMORPHEUS TransformerModel into an amorph policy file.

Module names follow the reference code: encoder, transformer_encoder.layers.{i}
(self_attn.in_proj_weight/in_proj_bias, self_attn.out_proj, linear1, linear2, norm1, norm2),
optional transformer_encoder.norm, decoder. Sizes, the final norm and the decoder's
concatenation are read from the shapes; the head count cannot be, so --heads is required.
Actor files apply tanh (times --max-action); --critic files output the raw per-limb Q.

A checkpoint of the whole policy (keys "actor.encoder.weight", "critic1....") works too: a single
common prefix is stripped, or pick one with --prefix.

--verify checks the result: it runs the model in PyTorch and the written file in `amorph act`
(--amorph, default build/cli/amorph or amorph on PATH) on the same random tokens for several limb
counts, and fails, writing nothing, when they differ by more than 1e-4. The PyTorch side is the
saved module itself when the file holds one (torch.save(model)): then a wrong --heads is caught,
since the module knows its own. A bare state_dict does not say its head count, so it is run in
the reference module (tools/python/amorpheus_torch.py) built with --heads: that checks the
conversion of every tensor and option, not the head count.

Needs Debian's python3-torch and python3-flatbuffers, and flatc (flatbuffers-compiler) to
generate the schema's Python module. Run with /usr/bin/python3.
"""
import argparse
import datetime
import math
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import zlib

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "python"))

HERE = os.path.dirname(os.path.abspath(__file__))
SCHEMA = os.path.join(HERE, "..", "schemas", "policy.fbs")
FORMAT_MAJOR, FORMAT_MINOR = 1, 1
FILE_CRC32_VOFFSET = 4 + 2 * 6  # Policy.file_crc32 is the table's 7th field (schemas/policy.fbs)
VERSION = "torch_to_amorph 1.0"


class ConversionError(Exception):
    pass


def load_schema_module():
    """Generates the schema's Python code with flatc into a temporary folder and imports it."""
    out = tempfile.mkdtemp(prefix="amorph_fbs_")
    try:
        subprocess.run(["flatc", "--python", "-o", out, SCHEMA], check=True,
                       capture_output=True)
    except FileNotFoundError:
        raise ConversionError("flatc not found: install flatbuffers-compiler (tools/setup.sh)")
    except subprocess.CalledProcessError as e:
        raise ConversionError("flatc failed: " + e.stderr.decode(errors="replace"))
    sys.path.insert(0, out)
    import amorph.schema.Metadata as Metadata
    import amorph.schema.NetworkConfig as NetworkConfig
    import amorph.schema.Policy as Policy
    import amorph.schema.Tensor as Tensor
    return Metadata, NetworkConfig, Policy, Tensor


def default_token_layout(features, critic):
    base = {19: "smp-limb-19", 21: "nervenet-limb-21"}
    if critic and features - 1 in base:
        return base[features - 1] + "+action"
    return base.get(features, "custom-%d" % features)


def strip_prefix(state, prefix):
    if prefix is None:
        if "encoder.weight" in state:
            return state
        prefixes = sorted({k[:-len("encoder.weight")] for k in state
                           if k.endswith("encoder.weight") and "transformer_encoder" not in k})
        if len(prefixes) != 1:
            raise ConversionError(
                "cannot tell which model to convert: prefixes %s hold an encoder; pick one "
                "with --prefix" % (prefixes or "none"))
        prefix = prefixes[0]
    out = {k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)}
    if not out:
        raise ConversionError("no keys start with prefix '%s'" % prefix)
    return out


def build_tensors(state, heads):
    """Maps the reference's module names to amorph tensor names; checks every shape."""
    def get(name):
        if name not in state:
            raise ConversionError("state_dict has no '%s'" % name)
        return state[name].detach().cpu().float().numpy()

    enc_w = get("encoder.weight")
    if enc_w.ndim != 2:
        raise ConversionError("encoder.weight must be 2-D, got shape %s" % (enc_w.shape,))
    D, F = enc_w.shape
    if heads < 1 or D % heads:
        raise ConversionError("--heads %d does not divide d_model %d" % (heads, D))
    layer_ids = sorted({int(m.group(1)) for k in state
                        for m in [re.match(r"transformer_encoder\.layers\.(\d+)\.", k)] if m})
    if layer_ids != list(range(len(layer_ids))):
        raise ConversionError("encoder layers are not numbered 0..n-1: %s" % layer_ids)
    tensors = [("encoder.weight", enc_w), ("encoder.bias", get("encoder.bias"))]
    ff = None
    for i in layer_ids:
        p = "transformer_encoder.layers.%d." % i
        l1 = get(p + "linear1.weight")
        ff = l1.shape[0]
        names = [
            ("in_proj_weight", "self_attn.in_proj_weight", (3 * D, D)),
            ("in_proj_bias", "self_attn.in_proj_bias", (3 * D,)),
            ("out_proj_weight", "self_attn.out_proj.weight", (D, D)),
            ("out_proj_bias", "self_attn.out_proj.bias", (D,)),
            ("linear1_weight", "linear1.weight", (ff, D)),
            ("linear1_bias", "linear1.bias", (ff,)),
            ("linear2_weight", "linear2.weight", (D, ff)),
            ("linear2_bias", "linear2.bias", (D,)),
            ("norm1_weight", "norm1.weight", (D,)),
            ("norm1_bias", "norm1.bias", (D,)),
            ("norm2_weight", "norm2.weight", (D,)),
            ("norm2_bias", "norm2.bias", (D,)),
        ]
        for ours, theirs, shape in names:
            t = get(p + theirs)
            if tuple(t.shape) != shape:
                raise ConversionError("%s%s has shape %s, expected %s"
                                      % (p, theirs, tuple(t.shape), shape))
            tensors.append(("layers.%d.%s" % (i, ours), t))
    final_norm = "transformer_encoder.norm.weight" in state
    if final_norm:
        tensors += [("final_norm.weight", get("transformer_encoder.norm.weight")),
                    ("final_norm.bias", get("transformer_encoder.norm.bias"))]
    dec_w = get("decoder.weight")
    O, dec_in = dec_w.shape
    if dec_in == D + F:
        condition = True
    elif dec_in == D:
        condition = False
    else:
        raise ConversionError("decoder.weight has %d inputs; expected d_model %d or d_model + "
                              "features %d" % (dec_in, D, D + F))
    tensors += [("decoder.weight", dec_w), ("decoder.bias", get("decoder.bias"))]
    config = dict(features=F, d_model=D, heads=heads, ff_dim=ff if ff is not None else 1,
                  layers=len(layer_ids), outputs=O, final_norm=final_norm,
                  condition_decoder=condition)
    for name, t in tensors:
        if not np.all(np.isfinite(t)):
            raise ConversionError("tensor %s holds NaN or infinity" % name)
    return config, tensors


def serialize(config, tensors, metadata, schema):
    import flatbuffers
    Metadata, NetworkConfig, Policy, Tensor = schema
    b = flatbuffers.Builder(1 << 20)
    crc = 0
    offsets = []
    for name, t in tensors:
        data = np.ascontiguousarray(t, dtype="<f4").reshape(-1)
        raw = data.tobytes()
        crc = zlib.crc32(raw, crc)
        # The generated Python ignores force_align: align the data vector to 64 bytes by hand.
        b.StartVector(4, data.size, 64)
        b.head = b.Head() - len(raw)
        b.Bytes[b.Head():b.Head() + len(raw)] = raw
        b.vectorNumElems = data.size
        data_off = b.EndVector()
        Tensor.StartShapeVector(b, t.ndim)
        for d in reversed(t.shape):
            b.PrependUint32(d)
        shape_off = b.EndVector()
        name_off = b.CreateString(name)
        Tensor.Start(b)
        Tensor.AddName(b, name_off)
        Tensor.AddShape(b, shape_off)
        Tensor.AddData(b, data_off)
        offsets.append(Tensor.End(b))
    Policy.StartTensorsVector(b, len(offsets))
    for off in reversed(offsets):
        b.PrependUOffsetTRelative(off)
    tensors_off = b.EndVector()

    layout_off = b.CreateString(config["token_layout"])
    NetworkConfig.Start(b)
    NetworkConfig.AddFeaturesPerToken(b, config["features"])
    NetworkConfig.AddTokenLayout(b, layout_off)
    NetworkConfig.AddDModel(b, config["d_model"])
    NetworkConfig.AddHeads(b, config["heads"])
    NetworkConfig.AddFfDim(b, config["ff_dim"])
    NetworkConfig.AddLayers(b, config["layers"])
    NetworkConfig.AddOutputsPerToken(b, config["outputs"])
    NetworkConfig.AddEncoderScale(b, config["encoder_scale"])
    NetworkConfig.AddNormPlacement(b, 1 if config["pre_norm"] else 0)
    NetworkConfig.AddFinalNorm(b, config["final_norm"])
    NetworkConfig.AddConditionDecoder(b, config["condition_decoder"])
    NetworkConfig.AddOutputSquash(b, 0 if config["critic"] else 1)
    NetworkConfig.AddOutputScale(b, config["output_scale"])
    NetworkConfig.AddLayerNormEps(b, config["layer_norm_eps"])
    config_off = NetworkConfig.End(b)

    strings = {k: b.CreateString(metadata[k]) for k in ("role", "created_utc", "program_version", "notes")}
    trained = [b.CreateString(s) for s in metadata["trained_on"]]
    Metadata.StartTrainedOnVector(b, len(trained))
    for off in reversed(trained):
        b.PrependUOffsetTRelative(off)
    trained_off = b.EndVector()
    Metadata.Start(b)
    Metadata.AddRole(b, strings["role"])
    Metadata.AddTrainedOn(b, trained_off)
    Metadata.AddTrainingSteps(b, metadata["training_steps"])
    Metadata.AddCreatedUtc(b, strings["created_utc"])
    Metadata.AddProgramVersion(b, strings["program_version"])
    Metadata.AddNotes(b, strings["notes"])
    metadata_off = Metadata.End(b)

    Policy.Start(b)
    Policy.AddFormatMajor(b, FORMAT_MAJOR)
    Policy.AddFormatMinor(b, FORMAT_MINOR)
    Policy.AddConfig(b, config_off)
    Policy.AddTensors(b, tensors_off)
    Policy.AddWeightsCrc32(b, crc)
    Policy.AddMetadata(b, metadata_off)
    Policy.AddFileCrc32(b, 0xFFFFFFFF)  # a non-default placeholder, so the field is stored
    root = Policy.End(b)
    b.Finish(root, file_identifier=b"AMPH")
    return stamp_file_crc32(bytearray(b.Output()))


def stamp_file_crc32(buf):
    """Stores the CRC-32 of the whole buffer, read with the file_crc32 field as zero, in it."""
    root = struct.unpack_from("<I", buf, 0)[0]
    vtable = root - struct.unpack_from("<i", buf, root)[0]
    field = struct.unpack_from("<H", buf, vtable + FILE_CRC32_VOFFSET)[0]
    assert field != 0, "the file_crc32 field was not stored"
    struct.pack_into("<I", buf, root + field, 0)
    struct.pack_into("<I", buf, root + field, zlib.crc32(bytes(buf)))
    return bytes(buf)


def load_state_dict(path):
    return load_model(path)[0]


def load_model(path):
    """(state_dict, the saved nn.Module or None)."""
    import torch
    try:
        obj = torch.load(path, map_location="cpu")
    except Exception as e:  # torch raises many kinds here
        raise ConversionError("cannot load '%s' with torch.load: %s" % (path, e))
    module = None
    if isinstance(obj, torch.nn.Module):
        module = obj
        obj = obj.state_dict()
    if isinstance(obj, dict) and "state_dict" in obj and isinstance(obj["state_dict"], dict):
        obj = obj["state_dict"]
    if not isinstance(obj, dict):
        raise ConversionError("'%s' holds a %s, not a state_dict" % (path, type(obj).__name__))
    return obj, module


def convert(state, heads, critic=False, pre_norm=False, max_action=1.0, prefix=None,
            token_layout=None, trained_on=(), training_steps=0, notes="", eps=1e-5):
    """Returns the bytes of a policy file for a state_dict (a dict of tensors)."""
    state = strip_prefix(state, prefix)
    cfg, tensors = build_tensors(state, heads)
    cfg.update(encoder_scale=math.sqrt(cfg["d_model"]), pre_norm=pre_norm, critic=critic,
               output_scale=1.0 if critic else max_action, layer_norm_eps=eps,
               token_layout=token_layout or default_token_layout(cfg["features"], critic))
    metadata = dict(role="critic" if critic else "actor", trained_on=list(trained_on),
                    training_steps=training_steps,
                    created_utc=datetime.datetime.utcnow().strftime("%Y-%m-%dT%H:%M:%SZ"),
                    program_version=VERSION, notes=notes)
    return serialize(cfg, tensors, metadata, load_schema_module())


VERIFY_LIMBS = (1, 4, 9)
VERIFY_TOLERANCE = 1e-4


def find_amorph(given):
    """The amorph program for --verify: --amorph, else the build tree's, else the one on PATH."""
    for path in (given, os.path.join(HERE, "..", "build", "cli", "amorph"), shutil.which("amorph")):
        if path and os.path.isfile(path) and os.access(path, os.X_OK):
            return path
    raise ConversionError("--verify needs the amorph program: build it, or give --amorph PATH")


def saved_transformer(module, full_state, state):
    """The submodule of a saved module whose parameters are `state` (the converted model)."""
    prefixes = {k[:-len("encoder.weight")] for k in full_state
                if k.endswith("encoder.weight") and "transformer_encoder" not in k
                and k[:-len("encoder.weight")] + "encoder.weight" in full_state}
    for prefix in sorted(prefixes):
        if all(full_state.get(prefix + k) is v for k, v in state.items()):
            sub = module
            for part in [p for p in prefix.split(".") if p]:
                sub = getattr(sub, part, None)
                if sub is None:
                    break
            if sub is not None:
                return sub
    return None


def verify(state, heads, critic, pre_norm, max_action, prefix, policy_path, amorph, module=None):
    """Largest |PyTorch - amorph act| over random tokens of VERIFY_LIMBS limb counts."""
    import torch
    import amorpheus_torch

    full_state = state
    state = strip_prefix(state, prefix)
    cfg, _ = build_tensors(state, heads)
    model = saved_transformer(module, full_state, state) if module is not None else None
    if model is None:
        model = amorpheus_torch.TransformerModel(
            cfg["features"], cfg["outputs"], d_model=cfg["d_model"], heads=heads,
            ff_dim=cfg["ff_dim"], layers=cfg["layers"], final_norm=cfg["final_norm"],
            condition_decoder=cfg["condition_decoder"], norm_first=pre_norm)
        try:
            model.load_state_dict({k: v.float() for k, v in state.items()})
        except RuntimeError as e:
            raise ConversionError("--verify: the state_dict does not fit the reference module: %s"
                                  % e)
    model.eval()
    rng = np.random.default_rng(0)
    worst = 0.0
    for limbs in VERIFY_LIMBS:
        tokens = rng.standard_normal((limbs, cfg["features"])).astype(np.float32)
        try:
            with torch.no_grad():
                want = model(torch.from_numpy(tokens)[:, None, :])[:, 0, :].numpy()
        except Exception as e:  # a saved module of another shape or signature
            raise ConversionError("--verify: running the PyTorch model failed: %s" % e)
        if not critic:
            want = max_action * np.tanh(want)
        text = "\n".join(" ".join("%.9g" % v for v in row) for row in tokens) + "\n"
        run = subprocess.run([amorph, "act", "--policy", policy_path, "--tokens", "-"],
                             input=text.encode(), capture_output=True)
        if run.returncode != 0:
            raise ConversionError("--verify: amorph act failed: " +
                                  run.stderr.decode(errors="replace").strip())
        got = np.array([[float(v) for v in line.split()]
                        for line in run.stdout.decode().splitlines() if line.strip()])
        if got.shape != want.shape:
            raise ConversionError("--verify: amorph act gave %s values, PyTorch %s"
                                  % (got.shape, want.shape))
        worst = max(worst, float(np.max(np.abs(got - want))))
    return worst


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--state-dict", required=True, metavar="FILE", help="torch.save'd state_dict")
    ap.add_argument("--heads", required=True, type=int, help="attention heads (2 in the paper)")
    ap.add_argument("--critic", action="store_true", help="no tanh: per-limb Q values")
    ap.add_argument("--out", required=True, metavar="FILE", help="the policy file to write")
    ap.add_argument("--prefix", help="keep only keys with this prefix (e.g. 'critic1.')")
    ap.add_argument("--pre-norm", action="store_true", help="the layers were built norm_first")
    ap.add_argument("--max-action", type=float, default=1.0, help="actor output scale (1.0)")
    ap.add_argument("--token-layout", help="token contract name (default from the size)")
    ap.add_argument("--trained-on", default="", help="comma-separated morphology names")
    ap.add_argument("--training-steps", type=int, default=0)
    ap.add_argument("--verify", action="store_true",
                    help="run PyTorch and amorph on the same tokens; fail on a mismatch")
    ap.add_argument("--amorph", metavar="PATH", help="the amorph program for --verify")
    args = ap.parse_args(argv)
    try:
        state, module = load_model(args.state_dict)
        data = convert(state, args.heads, critic=args.critic,
                       pre_norm=args.pre_norm, max_action=args.max_action, prefix=args.prefix,
                       token_layout=args.token_layout,
                       trained_on=[s for s in args.trained_on.split(",") if s],
                       training_steps=args.training_steps,
                       notes="converted from " + os.path.basename(args.state_dict))
    except ConversionError as e:
        print("torch_to_amorph: " + str(e), file=sys.stderr)
        return 1
    tmp = args.out + ".tmp"
    with open(tmp, "wb") as f:
        f.write(data)
    if args.verify:
        try:
            worst = verify(state, args.heads, args.critic, args.pre_norm, args.max_action,
                           args.prefix, tmp, find_amorph(args.amorph), module)
        except ConversionError as e:
            os.remove(tmp)
            print("torch_to_amorph: " + str(e), file=sys.stderr)
            return 1
        if not worst <= VERIFY_TOLERANCE:
            os.remove(tmp)
            print("torch_to_amorph: --verify: amorph and PyTorch differ by %.3g (over %g) on "
                  "random tokens of %s limbs: not written (a wrong --heads or --pre-norm?)"
                  % (worst, VERIFY_TOLERANCE, "/".join(map(str, VERIFY_LIMBS))), file=sys.stderr)
            return 1
        print("verified: amorph and PyTorch agree to %.2g on random tokens of %s limbs"
              % (worst, "/".join(map(str, VERIFY_LIMBS))))
    os.replace(tmp, args.out)
    print("wrote %s (%d bytes)" % (args.out, len(data)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
