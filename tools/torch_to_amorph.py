#!/usr/bin/python3
"""Convert a PyTorch state_dict (AMORPHEUS transformer, SMP, NerveNet) into an amorph policy file.

--arch transformer (the default): module names follow the reference code: encoder,
transformer_encoder.layers.{i} (self_attn.in_proj_weight/in_proj_bias, self_attn.out_proj,
linear1, linear2, norm1, norm2), optional transformer_encoder.norm, decoder. Sizes, the final
norm and the decoder's concatenation are read from the shapes; the head count cannot be, so
--heads is required. Actor files apply tanh (times --max-action); --critic files output the raw
per-limb Q.

--arch smp: the reference's ActorGraphPolicy or, with --critic, CriticGraphPolicy
(ModularActor.py / ModularCritic.py; tools/python/smp_torch.py builds the same modules):
sNet.0.fc1/fc2/fc3, sNet.0.action_base or sNet.0.baseQ{q}, actor.0.action_base/msg_base/base,
critic.0.baseQ{q}/msg_base. Which messages it passes (both ways, bottom-up only, top-down only,
none) is read from which modules are there, every size from the shapes; --graph says which graph
it was trained on (morphology, star or line: the reference's --observation_graph_type, "tree"
there for star). The reference's aliases of the one shared module (sNet.1.*, sNet000.*,
actor001.*, ...) are checked to equal the .0 module's and left out. A top-down-only network's
shapes fix msg_dim * max_children and state size + msg_dim but not each: give --msg-dim (32 in
the reference) or --max-children. A critic outputs each limb's Q1, Q2 (one output per baseQ
head), an actor max_action * tanh(action).

--arch nervenet: tools/python/nervenet_torch.py's NerveNet (one model shared by every limb; the
computation is the comment above NerveNetConfig in schemas/policy.fbs), whose state_dict keys are
the file's tensor names: input, message.{k}, gru (weight_ih, weight_hh, bias_ih, bias_hh),
output.{k}. hidden_dim, the MLPs' hidden widths (one list for both MLPs, as the schema has it)
and the outputs per limb are read from the shapes. The number of propagation steps cannot be:
--propagation-steps is required. --graph says which graph it was trained on: morphology (the
default, as for SMP and as the original NerveNet), star, line or full. A saved module that says
its own steps or graph must agree with them. --critic: the tokens are the limb's state and
action and the file outputs the raw per-limb Q; an actor outputs max_action * tanh(.).

A checkpoint of the whole policy (keys "actor.encoder.weight", "critic1....", or for SMP
"actor.sNet.0.fc1.weight", "critic.critic.0.baseQ1...", for NerveNet "actor.gru.weight_ih") works
too: a single common prefix is stripped, or pick one with --prefix.

--verify checks the result: it runs the model in PyTorch and the written file in `amorph act`
(--amorph, default build/cli/amorph or amorph on PATH) on the same random tokens for several limb
counts (SMP and NerveNet: several robots, a walker's tree, its flipped twin, a star and a line,
given to `amorph act --parents`; NerveNet also a humanoid-like tree and a single limb), and
fails, writing nothing, when they differ by more than 1e-4. The PyTorch side is the saved
module itself when the file holds one (torch.save(model)): then a wrong --heads is caught, since
the module knows its own. A bare state_dict does not say its head count, so it is run in the
reference module (tools/python/amorpheus_torch.py, smp_torch.py for SMP) built with --heads:
that checks the conversion of every tensor and option, not the head count.
For NerveNet likewise: a saved nervenet_torch.NerveNet runs with its own propagation steps and
graph (and must agree with the flags); a bare state_dict runs in nervenet_torch's module built
with --propagation-steps and --graph.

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
FORMAT_MAJOR, FORMAT_MINOR = 2, 0
# Policy.file_crc32 is the table's 7th field (schemas/policy.fbs: format_major, format_minor,
# config, tensors, weights_crc32, metadata, file_crc32; unchanged in 2.0).
FILE_CRC32_VOFFSET = 4 + 2 * 6
VERSION = "torch_to_amorph 2.0"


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
    import amorph.schema.NerveNetConfig as NerveNetConfig
    import amorph.schema.NetworkConfig as NetworkConfig
    import amorph.schema.Policy as Policy
    import amorph.schema.SmpConfig as SmpConfig
    import amorph.schema.Tensor as Tensor
    import amorph.schema.TransformerConfig as TransformerConfig
    return dict(Metadata=Metadata, NerveNetConfig=NerveNetConfig, NetworkConfig=NetworkConfig,
                Policy=Policy, SmpConfig=SmpConfig, Tensor=Tensor,
                TransformerConfig=TransformerConfig)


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


# The union Architecture's member numbers and the schema's enums (schemas/policy.fbs).
ARCH_TRANSFORMER, ARCH_SMP, ARCH_NERVENET = 1, 2, 3
SMP_MESSAGES = {"both_ways": 0, "bottom_up": 1, "top_down": 2, "none": 3}
GRAPH_KINDS = {"morphology": 0, "star": 1, "line": 2}  # SMP's graphs
NERVENET_GRAPH_KINDS = dict(GRAPH_KINDS, full=3)      # NerveNet's: the fully connected one too


def write_transformer_table(b, config, schema):
    """TransformerConfig, as runtime/src/arch/transformer.cpp's write_arch_table writes it."""
    T = schema["TransformerConfig"]
    T.Start(b)
    T.AddDModel(b, config["d_model"])
    T.AddHeads(b, config["heads"])
    T.AddFfDim(b, config["ff_dim"])
    T.AddLayers(b, config["layers"])
    T.AddEncoderScale(b, config["encoder_scale"])
    T.AddNormPlacement(b, 1 if config["pre_norm"] else 0)
    T.AddFinalNorm(b, config["final_norm"])
    T.AddConditionDecoder(b, config["condition_decoder"])
    T.AddLayerNormEps(b, config["layer_norm_eps"])
    return ARCH_TRANSFORMER, T.End(b)


def write_smp_table(b, config, schema):
    """SmpConfig, as runtime/src/arch/smp.cpp's write_arch_table writes it."""
    T = schema["SmpConfig"]
    T.Start(b)
    T.AddMessages(b, SMP_MESSAGES[config["messages"]])
    T.AddGraph(b, GRAPH_KINDS[config["graph"]])
    T.AddMsgDim(b, config["msg_dim"])
    T.AddMaxChildren(b, config["max_children"])
    T.AddUpHidden(b, config["up_hidden"])
    T.AddMlpHidden1(b, config["mlp_hidden1"])
    T.AddMlpHidden2(b, config["mlp_hidden2"])
    T.AddActionFeatures(b, config["action_features"])
    return ARCH_SMP, T.End(b)


def write_nervenet_table(b, config, schema):
    """NerveNetConfig, as runtime/src/arch/nervenet.cpp's write_arch_table writes it."""
    T = schema["NerveNetConfig"]
    T.StartMlpHiddenVector(b, len(config["mlp_hidden"]))
    for w in reversed(config["mlp_hidden"]):
        b.PrependUint32(w)
    widths_off = b.EndVector()
    T.Start(b)
    T.AddGraph(b, NERVENET_GRAPH_KINDS[config["graph"]])
    T.AddHiddenDim(b, config["hidden_dim"])
    T.AddPropagationSteps(b, config["propagation_steps"])
    T.AddMlpHidden(b, widths_off)
    return ARCH_NERVENET, T.End(b)


def serialize(config, tensors, metadata, schema):
    """A format 2.0 file (runtime/src/policy_writer.cpp): NetworkConfig's common fields and the
    architecture table (config["arch"]), the 1.x transformer fields left out."""
    import flatbuffers
    Metadata, NetworkConfig, Policy, Tensor = (schema[k] for k in
                                               ("Metadata", "NetworkConfig", "Policy", "Tensor"))
    b = flatbuffers.Builder(1 << 20)
    b.ForceDefaults(True)  # every field explicit, defaults included, as the C++ writer does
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
    writer = {"transformer": write_transformer_table, "smp": write_smp_table,
              "nervenet": write_nervenet_table}[config["arch"]]
    arch_type, arch_off = writer(b, config, schema)
    NetworkConfig.Start(b)
    NetworkConfig.AddFeaturesPerToken(b, config["features"])
    NetworkConfig.AddTokenLayout(b, layout_off)
    NetworkConfig.AddOutputsPerToken(b, config["outputs"])
    NetworkConfig.AddOutputSquash(b, 0 if config["critic"] else 1)
    NetworkConfig.AddOutputScale(b, config["output_scale"])
    NetworkConfig.AddArchitectureType(b, arch_type)
    NetworkConfig.AddArchitecture(b, arch_off)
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
    """Returns the bytes of a policy file for a transformer's state_dict (a dict of tensors)."""
    state = strip_prefix(state, prefix)
    cfg, tensors = build_tensors(state, heads)
    cfg.update(arch="transformer", encoder_scale=math.sqrt(cfg["d_model"]), pre_norm=pre_norm,
               critic=critic, output_scale=1.0 if critic else max_action, layer_norm_eps=eps,
               token_layout=token_layout or default_token_layout(cfg["features"], critic))
    return serialize(cfg, tensors, make_metadata(critic, trained_on, training_steps, notes),
                     load_schema_module())


def make_metadata(critic, trained_on, training_steps, notes):
    return dict(role="critic" if critic else "actor", trained_on=list(trained_on),
                training_steps=training_steps,
                created_utc=datetime.datetime.utcnow().strftime("%Y-%m-%dT%H:%M:%SZ"),
                program_version=VERSION, notes=notes)


# SMP (--arch smp) ------------------------------------------------------------------------------

# A key of the reference's shared module: "sNet.0.fc1.weight" (its ModuleList, one entry per limb,
# all the same module) or "sNet000.fc1.weight" (the aliases torchfold needs).
SMP_KEY = re.compile(r"^(sNet|actor|critic)(?:\.(\d+)|(\d{3}))\.(.+)$")
# Where a key names an SMP module's first layer, whatever comes before it (the prefix).
SMP_ANCHOR = re.compile(r"(?:^|(?<=\.))(?:sNet|actor|critic)\.0\."
                        r"(?:fc1|action_base|msg_base|base|baseQ\d+)\.")
MAX_CRITIC_HEADS = 8  # runtime/src/arch/smp.cpp
SMP_MESSAGES_SAID = {"both_ways": "messages both ways", "bottom_up": "bottom-up messages only",
                     "top_down": "top-down messages only", "none": "no messages"}


def strip_smp_prefix(state, prefix):
    """The keys of the one SMP network to convert, its prefix (if any) taken off."""
    if prefix is None:
        prefixes = sorted({k[:m.start()] for k in state for m in [SMP_ANCHOR.search(k)] if m})
        if not prefixes:
            raise ConversionError(
                "no SMP network in the state_dict: expected keys like sNet.0.fc1.weight, "
                "actor.0.action_base.l1.weight or critic.0.baseQ1.l1.weight (the reference's "
                "ModularActor / ModularCritic)")
        if len(prefixes) != 1:
            raise ConversionError(
                "cannot tell which model to convert: prefixes %s hold an SMP network; pick one "
                "with --prefix" % ["%s" % p for p in prefixes])
        prefix = prefixes[0]
    out = {k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)}
    if not out:
        raise ConversionError("no keys start with prefix '%s'" % prefix)
    return out, prefix


def canonical_smp_state(state, shown):
    """{"sNet.fc1.weight": tensor, ...}: the reference's keys with its ".0" dropped. Every alias
    of the shared module (sNet.1.*, sNet000.*, actor001.*, ...) must equal the .0 module's."""
    import torch
    canon, aliases = {}, []
    for k, v in state.items():
        m = SMP_KEY.match(k)
        if not m:
            raise ConversionError(
                "state_dict key '%s' is not part of an SMP network (expected sNet.0.*, "
                "actor.0.* or critic.0.*)" % shown(k))
        module, index, _, rest = m.groups()
        if index is not None and int(index) == 0:
            canon[module + "." + rest] = v
        else:
            aliases.append((k, module + "." + rest))
    for k, ours in aliases:
        module, rest = ours.split(".", 1)
        first = shown("%s.0.%s" % (module, rest))
        if ours not in canon:
            raise ConversionError("state_dict key '%s' is an alias of '%s', which is missing"
                                  % (shown(k), first))
        a, b = state[k].detach().cpu(), canon[ours].detach().cpu()
        if a.shape != b.shape or not torch.equal(a, b):
            raise ConversionError(
                "state_dict key '%s' differs from '%s': SMP shares one module across all "
                "limbs, so its copies must be equal" % (shown(k), first))
    return canon


def smp_messages_of(canon, critic):
    """Which messages the network passes, from which modules it has; and checks the role."""
    def has(prefix):
        return any(k.startswith(prefix) for k in canon)

    if critic and (has("actor.") or has("sNet.action_base.")):
        raise ConversionError("the state_dict holds an SMP actor (actor.0.* or "
                              "sNet.0.action_base), not a critic: drop --critic")
    if not critic and (has("critic.") or has("sNet.baseQ")):
        raise ConversionError("the state_dict holds an SMP critic (critic.0.* or "
                              "sNet.0.baseQ*): pass --critic")
    top = "critic." if critic else "actor."
    up = has("sNet.")
    down = has(top + "msg_base.")
    if up and down:
        return "both_ways"
    if up:
        return "bottom_up"
    if down:
        return "top_down"
    if has(top):
        return "none"
    raise ConversionError("the state_dict holds no SMP %s module (%s0.*)"
                          % ("critic" if critic else "actor", top))


def build_smp_tensors(state, critic, msg_dim=None, max_children=None, shown=lambda k: k):
    """(config, tensors, canonical state) of an SMP state_dict in the reference's layout, its
    prefix already stripped; every shape is checked against the others. shown(key) is how to
    name a key in an error (the key as the file holds it)."""
    for flag, value in (("--msg-dim", msg_dim), ("--max-children", max_children)):
        if value is not None and value < 1:
            raise ConversionError("%s %d: must be at least 1" % (flag, value))
    canon = canonical_smp_state(state, shown)
    messages = smp_messages_of(canon, critic)
    used = []

    def ref_name(ours):
        module, rest = ours.split(".", 1)
        return shown("%s.0.%s" % (module, rest))

    def get(ours):
        if ours not in canon:
            raise ConversionError("state_dict has no '%s'" % ref_name(ours))
        used.append(ours)
        return canon[ours].detach().cpu().float().numpy()

    def linear(name, inputs=None, outputs=None):
        w, b = get(name + "weight"), get(name + "bias")
        if w.ndim != 2:
            raise ConversionError("%s must be 2-D, got shape %s"
                                  % (ref_name(name + "weight"), tuple(w.shape)))
        if b.shape != (w.shape[0],):
            raise ConversionError("%s has shape %s, expected (%d,) (%s is %s)"
                                  % (ref_name(name + "bias"), tuple(b.shape), w.shape[0],
                                     ref_name(name + "weight"), tuple(w.shape)))
        for what, want, got in (("inputs", inputs, w.shape[1]), ("outputs", outputs, w.shape[0])):
            if want is not None and got != want[0]:
                raise ConversionError("%s has %d %s, expected %d (%s)"
                                      % (ref_name(name + "weight"), got, what, want[0], want[1]))
        return w.shape

    widths = {}  # the MLP bases' hidden sizes: one pair for every MLP (SmpConfig)

    def mlp(name, inputs=None, outputs=None):
        h1, n_in = linear(name + "l1.", inputs)
        h2, _ = linear(name + "l2.", (h1, "%s's outputs" % ref_name(name + "l1.weight")))
        n_out, _ = linear(name + "l3.", (h2, "%s's outputs" % ref_name(name + "l2.weight")),
                          outputs)
        if not widths:
            widths.update(h1=h1, h2=h2, first=ref_name(name + "l1.weight"))
        elif (h1, h2) != (widths["h1"], widths["h2"]):
            raise ConversionError(
                "%s has hidden sizes %d-%d but %s %d-%d: amorph's SMP has one pair of MLP "
                "widths for every MLP base" % (ref_name(name + "l1.weight"), h1, h2,
                                               widths["first"], widths["h1"], widths["h2"]))
        return n_in, n_out

    A = 1 if critic else 0
    top = "critic." if critic else "actor."
    head_module = "sNet." if messages == "bottom_up" else top
    if critic:
        qs = sorted(int(m.group(1)) for k in canon
                    for m in [re.match(re.escape(head_module) + r"baseQ(\d+)\.l1\.weight$", k)]
                    if m)
        if not qs:
            raise ConversionError("state_dict has no '%s'" % ref_name(head_module +
                                                                         "baseQ1.l1.weight"))
        if qs != list(range(1, len(qs) + 1)) or len(qs) > MAX_CRITIC_HEADS:
            raise ConversionError("the critic's Q heads must be %sbaseQ1..baseQn with n <= %d, "
                                  "found baseQ%s" % (ref_name(head_module)[:-1] + ".",
                                                     MAX_CRITIC_HEADS, qs))
        heads = [head_module + "baseQ%d." % q for q in qs]
    else:
        heads = [head_module + ("base." if messages == "none" else "action_base.")]

    M = C = U = None
    if messages in ("both_ways", "bottom_up"):
        U, F = linear("sNet.fc1.")
        fc1_outputs = (U, "%s's outputs" % ref_name("sNet.fc1.weight"))
        M, _ = linear("sNet.fc3.", fc1_outputs)
        _, up_in = linear("sNet.fc2.", None, fc1_outputs)
        if M < 1 or (up_in - U) % M or up_in - U < M:
            raise ConversionError(
                "%s has %d inputs: expected fc1's %d outputs plus msg_dim %d times max_children"
                % (ref_name("sNet.fc2.weight"), up_in, U, M))
        C = (up_in - U) // M
        S = F - A
        if S < 1:
            raise ConversionError("%s has %d inputs: too few for a critic's state and action"
                                  % (ref_name("sNet.fc1.weight"), F))
    if messages == "top_down":
        down_in, down_out = mlp(top + "msg_base.")
        if msg_dim is None and max_children is None:
            raise ConversionError(
                "a top-down-only SMP's shapes (%s: %d inputs = state + msg_dim, %d outputs = "
                "msg_dim * max_children) do not fix msg_dim: give --msg-dim (32 in the "
                "reference) or --max-children" % (ref_name(top + "msg_base.l1.weight"),
                                                   down_in, down_out))
        M = msg_dim if msg_dim is not None else (down_out // max_children
                                                 if down_out % max_children == 0 else 0)
        if M < 1 or down_out % M:
            raise ConversionError("%s has %d outputs: not msg_dim times max_children for %s"
                                  % (ref_name(top + "msg_base.l3.weight"), down_out,
                                     "--msg-dim %d" % msg_dim if msg_dim is not None else
                                     "--max-children %d" % max_children))
        C = down_out // M
        S = down_in - M
        if S < 1:
            raise ConversionError("%s has %d inputs: no room for a state beside msg_dim %d"
                                  % (ref_name(top + "msg_base.l1.weight"), down_in, M))
        F = S + A
    elif messages == "both_ways":
        mlp(top + "msg_base.", (2 * M, "msg_dim, twice: the up message and the parent's slice"),
            (M * C, "msg_dim * max_children"))
    if messages == "none":
        n_in, _ = mlp(heads[0])
        F = n_in
        S = F - A
        if S < 1:
            raise ConversionError("%s has %d inputs: too few for a critic's state and action"
                                  % (ref_name(heads[0] + "l1.weight"), F))
        M = msg_dim if msg_dim is not None else 32
        # No messages: max_children only bounds the robots the runtime accepts; the most it
        # allows, unless given.
        C = max_children if max_children is not None else 256

    head_in = {"none": F, "bottom_up": F + M * C,
               "both_ways": M + A + M, "top_down": S + A + M}[messages]
    why_in = {"none": "features", "bottom_up": "features + msg_dim * max_children",
              "both_ways": "msg_dim + action + msg_dim" if critic else "msg_dim + msg_dim",
              "top_down": "state + action + msg_dim" if critic else "state + msg_dim"}[messages]
    outputs = []
    for head in heads:
        _, n_out = mlp(head, (head_in, why_in), (1, "one Q per head") if critic else None)
        outputs.append(n_out)
    O = len(heads) if critic else outputs[0]

    for given, value, flag in ((msg_dim, M, "--msg-dim"), (max_children, C, "--max-children")):
        if given is not None and given != value:
            raise ConversionError("%s %d contradicts the shapes, which say %d"
                                  % (flag, given, value))
    unused = sorted(set(canon) - set(used))
    if unused:
        raise ConversionError("state_dict key '%s' is not part of an SMP %s that passes %s"
                              % (ref_name(unused[0]), "critic" if critic else "actor",
                                 SMP_MESSAGES_SAID[messages]))

    # The runtime's tensor order (runtime/src/arch/smp.cpp, add_expected_tensors).
    order = []
    if messages in ("both_ways", "bottom_up"):
        order += ["sNet.fc1.", "sNet.fc2.", "sNet.fc3."]
    mlps = ([top + "msg_base."] if messages in ("both_ways", "top_down") else []) + heads
    for name in mlps:
        order += [name + "l1.", name + "l2.", name + "l3."]
    tensors = []
    for name in order:
        for part in ("weight", "bias"):
            t = canon[name + part].detach().cpu().float().numpy()
            if not np.all(np.isfinite(t)):
                raise ConversionError("tensor %s holds NaN or infinity" % ref_name(name + part))
            tensors.append((name + part, t))
    config = dict(features=F, outputs=O, messages=messages, msg_dim=M, max_children=C,
                  up_hidden=U if U is not None else 64,
                  mlp_hidden1=widths.get("h1", 400), mlp_hidden2=widths.get("h2", 300),
                  action_features=A, num_q=len(heads) if critic else 0)
    for key in ("msg_dim", "max_children", "up_hidden", "mlp_hidden1", "mlp_hidden2"):
        if not 1 <= config[key] <= (256 if key == "max_children" else
                                    1024 if key == "msg_dim" else 4096):
            raise ConversionError("%s = %d is outside what amorph runs" % (key, config[key]))
    return config, tensors, canon


def smp_hints(module, prefix):
    """msg_dim and max_children from a saved module (the network at `prefix` in it), if any."""
    sub = saved_submodule(module, prefix)
    hints = {}
    for key in ("msg_dim", "max_children"):
        v = getattr(sub, key, None) if sub is not None else None
        if isinstance(v, int):
            hints[key] = v
    return sub, hints


def saved_submodule(module, prefix):
    sub = module
    for part in [p for p in (prefix or "").split(".") if p]:
        sub = getattr(sub, part, None)
        if sub is None:
            return None
    return sub


def convert_smp(state, critic=False, max_action=1.0, prefix=None, graph="morphology",
                msg_dim=None, max_children=None, token_layout=None, trained_on=(),
                training_steps=0, notes="", module=None, on_note=None):
    """Returns the bytes of a policy file for an SMP state_dict (the reference's layout).
    on_note(text), if given, hears what the shapes alone did not say."""
    if graph not in GRAPH_KINDS:
        raise ConversionError("--graph %s: SMP runs on morphology, star or line" % graph)
    cfg, tensors = smp_config(state, critic, prefix, msg_dim, max_children, module)[:2]
    if on_note and cfg["messages"] == "top_down":
        on_note("top-down only: with msg_dim %d and max_children %d the state is %d features "
                "per limb (the shapes fix only their sums and products)"
                % (cfg["msg_dim"], cfg["max_children"], cfg["features"] - cfg["action_features"]))
    cfg.update(arch="smp", graph=graph, critic=critic, output_scale=1.0 if critic else max_action,
               token_layout=token_layout or default_token_layout(cfg["features"], critic))
    return serialize(cfg, tensors, make_metadata(critic, trained_on, training_steps, notes),
                     load_schema_module())


def smp_config(state, critic, prefix, msg_dim, max_children, module=None):
    """(config, tensors, canonical state, the saved submodule or None) of an SMP state_dict."""
    state, prefix = strip_smp_prefix(state, prefix)
    sub, hints = smp_hints(module, prefix) if module is not None else (None, {})
    for key, given in (("msg_dim", msg_dim), ("max_children", max_children)):
        if given is not None and key in hints and hints[key] != given:
            raise ConversionError("--%s %d contradicts the saved module's %s %d"
                                  % (key.replace("_", "-"), given, key, hints[key]))
    msg_dim = msg_dim if msg_dim is not None else hints.get("msg_dim")
    max_children = max_children if max_children is not None else hints.get("max_children")
    cfg, tensors, canon = build_smp_tensors(state, critic, msg_dim, max_children,
                                            shown=lambda k: prefix + k)
    return cfg, tensors, canon, sub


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
        got = amorph_act(amorph, policy_path, tokens)
        if got.shape != want.shape:
            raise ConversionError("--verify: amorph act gave %s values, PyTorch %s"
                                  % (got.shape, want.shape))
        worst = max(worst, float(np.max(np.abs(got - want))))
    return worst


def amorph_act(amorph, policy_path, tokens, parents=None):
    """`amorph act` on tokens (limbs x features): its outputs (limbs x outputs)."""
    text = "\n".join(" ".join("%.9g" % v for v in row) for row in tokens) + "\n"
    cmd = [amorph, "act", "--policy", policy_path, "--tokens", "-"]
    if parents is not None:
        cmd.append("--parents=" + ",".join(str(p) for p in parents))
    run = subprocess.run(cmd, input=text.encode(), capture_output=True)
    if run.returncode != 0:
        raise ConversionError("--verify: amorph act failed: " +
                              run.stderr.decode(errors="replace").strip())
    return np.array([[float(v) for v in line.split()]
                     for line in run.stdout.decode().splitlines() if line.strip()])


# The robots --verify runs an SMP file on, by their own trees (the file's graph kind is made
# from them, as the runtime makes it). The star has max_children legs (at most 6); a robot whose
# graph has a limb with more children than max_children is left out (the runtime refuses it).
SMP_VERIFY_ROBOTS = (
    ("walker", [-1, 0, 1, 2, 0, 4, 5]),
    ("flipped walker", [-2, 0, 1, 2, 0, 4, 5]),
    ("star", None),
    ("line", [-1, 0, 1, 2, 3]),
    ("single limb", [-1]),
)


def smp_verify_robots(cfg, graph):
    import smp_torch
    robots = []
    for name, parents in SMP_VERIFY_ROBOTS:
        if parents is None:
            parents = [-1] + [0] * min(cfg["max_children"], 6)
        tree = smp_torch.graph_parents(parents, graph)
        if max(tree[1:].count(i) for i in range(len(tree))) <= cfg["max_children"]:
            robots.append((name, parents, tree))
    return robots


def smp_model(cfg, canon, max_action, saved=None):
    """The PyTorch SMP to check against: the saved module, else smp_torch's built from cfg with
    the state_dict's weights."""
    import torch
    import smp_torch
    if isinstance(saved, torch.nn.Module):
        return saved
    common = dict(msg_dim=cfg["msg_dim"], max_children=cfg["max_children"],
                  messages=cfg["messages"], up_hidden=cfg["up_hidden"],
                  hidden1=cfg["mlp_hidden1"], hidden2=cfg["mlp_hidden2"])
    S = cfg["features"] - cfg["action_features"]
    if cfg["action_features"]:
        model = smp_torch.SmpCritic(S, 1, num_q=cfg["num_q"], **common)
    else:
        model = smp_torch.SmpActor(S, cfg["outputs"], max_action=max_action, **common)
    state = {}
    for name, t in canon.items():
        module, rest = name.split(".", 1)
        state["%s.0.%s" % (module, rest)] = t.float()
    try:
        model.load_state_dict(state)
    except RuntimeError as e:
        raise ConversionError("--verify: the state_dict does not fit smp_torch's module: %s" % e)
    return model


def verify_smp(state, critic, max_action, prefix, graph, msg_dim, max_children, policy_path,
               amorph, module=None):
    """Largest |PyTorch - amorph act --parents| over random tokens on smp_verify_robots, and
    the robots' names."""
    import torch
    cfg, _, canon, saved = smp_config(state, critic, prefix, msg_dim, max_children, module)
    model = smp_model(cfg, canon, max_action, saved)
    model.eval()
    rng = np.random.default_rng(0)
    F, S, O = cfg["features"], cfg["features"] - cfg["action_features"], cfg["outputs"]
    worst = 0.0
    robots = smp_verify_robots(cfg, graph)
    for _, parents, tree in robots:
        L = len(parents)
        tokens = rng.standard_normal((L, F)).astype(np.float32)
        x = torch.from_numpy(tokens)
        try:
            with torch.no_grad():
                if critic:
                    qs = model(x[:, :S].reshape(1, L * S), x[:, S].reshape(1, L), tree)
                    want = torch.stack([q.reshape(L) for q in qs], dim=-1).numpy()
                else:
                    want = model(x[:, :S].reshape(1, L * S), tree).reshape(L, O).numpy()
        except Exception as e:  # a saved module of another shape or signature
            raise ConversionError("--verify: running the PyTorch model failed: %s" % e)
        got = amorph_act(amorph, policy_path, tokens, parents)
        if got.shape != want.shape:
            raise ConversionError("--verify: amorph act gave %s values, PyTorch %s"
                                  % (got.shape, want.shape))
        worst = max(worst, float(np.max(np.abs(got - want))))
    return worst, [name for name, _, _ in robots]


# NerveNet (--arch nervenet) ------------------------------------------------------------------

NERVENET_ANCHOR = "gru.weight_ih"
NERVENET_MAX_MLP_HIDDEN = 4  # runtime/include/amorph/arch/nervenet.h, kMaxMlpLayers
NERVENET_MAX_STEPS = 16      # schemas/policy.fbs, propagation_steps 0..16


def strip_nervenet_prefix(state, prefix):
    """The keys of the one NerveNet to convert, its prefix (if any) taken off."""
    if prefix is None:
        prefixes = sorted({k[:-len(NERVENET_ANCHOR)] for k in state
                           if k.endswith(NERVENET_ANCHOR)
                           and (k == NERVENET_ANCHOR or k[-len(NERVENET_ANCHOR) - 1] == ".")})
        if not prefixes:
            raise ConversionError(
                "no NerveNet in the state_dict: expected keys input.weight, message.0.weight, "
                "gru.weight_ih, output.0.weight (tools/python/nervenet_torch.py)")
        if len(prefixes) != 1:
            raise ConversionError(
                "cannot tell which model to convert: prefixes %s hold a NerveNet; pick one "
                "with --prefix" % prefixes)
        prefix = prefixes[0]
    out = {k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)}
    if not out:
        raise ConversionError("no keys start with prefix '%s'" % prefix)
    return out, prefix


def build_nervenet_tensors(state, shown=lambda k: k):
    """(config, tensors) of a NerveNet state_dict (nervenet_torch's layout), its prefix already
    stripped; every shape is checked against the others. shown(key) names a key in an error."""
    used = []

    def get(name):
        if name not in state:
            raise ConversionError("state_dict has no '%s'" % shown(name))
        used.append(name)
        return state[name].detach().cpu().float().numpy()

    def linear(name, inputs=None, outputs=None):
        w, b = get(name + "weight"), get(name + "bias")
        if w.ndim != 2:
            raise ConversionError("%s must be 2-D, got shape %s"
                                  % (shown(name + "weight"), tuple(w.shape)))
        if b.shape != (w.shape[0],):
            raise ConversionError("%s has shape %s, expected (%d,) (%s is %s)"
                                  % (shown(name + "bias"), tuple(b.shape), w.shape[0],
                                     shown(name + "weight"), tuple(w.shape)))
        for what, want, got in (("inputs", inputs, w.shape[1]), ("outputs", outputs, w.shape[0])):
            if want is not None and got != want[0]:
                raise ConversionError("%s has %d %s, expected %d (%s)"
                                      % (shown(name + "weight"), got, what, want[0], want[1]))
        return w.shape

    def layers_of(mlp):
        ids = sorted({int(m.group(1)) for k in state
                      for m in [re.match(re.escape(mlp) + r"\.(\d+)\.", k)] if m})
        if not ids:
            raise ConversionError("state_dict has no '%s'" % shown(mlp + ".0.weight"))
        if ids != list(range(len(ids))):
            raise ConversionError("the %s MLP's layers are not numbered 0..n-1: %s"
                                  % (shown(mlp), ids))
        if len(ids) > NERVENET_MAX_MLP_HIDDEN + 1:
            raise ConversionError("the %s MLP has %d layers: amorph's NerveNet takes at most %d "
                                  "hidden layers" % (shown(mlp), len(ids), NERVENET_MAX_MLP_HIDDEN))
        return len(ids)

    H, F = linear("input.")
    n_message, n_output = layers_of("message"), layers_of("output")
    if n_message != n_output:
        raise ConversionError("the message MLP has %d layers and the output MLP %d: amorph's "
                              "NerveNet has one list of hidden widths for both"
                              % (n_message, n_output))
    widths, width = [], H
    for k in range(n_message):
        last = k + 1 == n_message
        out, _ = linear("message.%d." % k, (width, "the previous layer's outputs" if k else
                                            "hidden_dim, input.weight's outputs"),
                        (H, "hidden_dim: the message MLP ends in the state's size") if last
                        else None)
        if not last:
            widths.append(out)
        width = out
    for name, shape in (("gru.weight_ih", (3 * H, H)), ("gru.weight_hh", (3 * H, H)),
                        ("gru.bias_ih", (3 * H,)), ("gru.bias_hh", (3 * H,))):
        t = get(name)
        if tuple(t.shape) != shape:
            raise ConversionError("%s has shape %s, expected %s (a GRUCell of hidden_dim %d)"
                                  % (shown(name), tuple(t.shape), shape, H))
    width = H
    for k in range(n_output):
        last = k + 1 == n_output
        out, _ = linear("output.%d." % k, (width, "the previous layer's outputs" if k else
                                           "hidden_dim"),
                        None if last else (widths[k], "message.%d's outputs: one list of hidden "
                                                      "widths for both MLPs" % k))
        width = out
    O = width
    unused = sorted(set(state) - set(used))
    if unused:
        raise ConversionError("state_dict key '%s' is not part of a NerveNet (input, message.k, "
                              "gru, output.k)" % shown(unused[0]))
    for key, value, most in (("features", F, 1024), ("hidden_dim", H, 4096), ("outputs", O, 1024)):
        if not 1 <= value <= most:
            raise ConversionError("%s = %d is outside what amorph runs (1..%d)"
                                  % (key, value, most))
    for w in widths:
        if not 1 <= w <= 4096:
            raise ConversionError("mlp_hidden width %d is outside what amorph runs (1..4096)" % w)
    # The runtime's tensor order (runtime/src/arch/nervenet.cpp, add_expected_tensors).
    order = (["input."] + ["message.%d." % k for k in range(n_message)])
    names = [n + p for n in order for p in ("weight", "bias")]
    names += ["gru.weight_ih", "gru.weight_hh", "gru.bias_ih", "gru.bias_hh"]
    names += ["output.%d.%s" % (k, p) for k in range(n_output) for p in ("weight", "bias")]
    tensors = []
    for name in names:
        t = state[name].detach().cpu().float().numpy()
        if not np.all(np.isfinite(t)):
            raise ConversionError("tensor %s holds NaN or infinity" % shown(name))
        tensors.append((name, t))
    return dict(features=F, outputs=O, hidden_dim=H, mlp_hidden=widths), tensors


def nervenet_saved(module, prefix):
    """The saved module at `prefix` if it is a NerveNet that knows its own settings
    (nervenet_torch.NerveNet: propagation_steps and graph), else None."""
    sub = saved_submodule(module, prefix) if module is not None else None
    if sub is None or not isinstance(getattr(sub, "propagation_steps", None), int) or \
            getattr(sub, "graph", None) not in NERVENET_GRAPH_KINDS:
        return None
    return sub


def nervenet_config(state, prefix, propagation_steps, graph, module=None):
    """(config, tensors, canonical state, the saved module or None) of a NerveNet state_dict."""
    if propagation_steps is None:
        raise ConversionError("--propagation-steps is required for --arch nervenet: the shapes "
                              "cannot tell it (4 in the original)")
    if not 0 <= propagation_steps <= NERVENET_MAX_STEPS:
        raise ConversionError("--propagation-steps %d: must be in 0..%d"
                              % (propagation_steps, NERVENET_MAX_STEPS))
    if graph not in NERVENET_GRAPH_KINDS:
        raise ConversionError("--graph %s: NerveNet runs on %s" % (graph,
                              ", ".join(sorted(NERVENET_GRAPH_KINDS))))
    state, prefix = strip_nervenet_prefix(state, prefix)
    saved = nervenet_saved(module, prefix)
    if saved is not None:
        for flag, given, own in (("--propagation-steps", propagation_steps,
                                  saved.propagation_steps), ("--graph", graph, saved.graph)):
            if given != own:
                raise ConversionError("%s %s contradicts the saved module, which says %s"
                                      % (flag, given, own))
    cfg, tensors = build_nervenet_tensors(state, shown=lambda k: prefix + k)
    cfg.update(propagation_steps=propagation_steps, graph=graph)
    return cfg, tensors, state, saved


def convert_nervenet(state, critic=False, max_action=1.0, prefix=None, graph="morphology",
                     propagation_steps=None, token_layout=None, trained_on=(), training_steps=0,
                     notes="", module=None):
    """Returns the bytes of a policy file for a NerveNet state_dict (nervenet_torch's layout)."""
    cfg, tensors = nervenet_config(state, prefix, propagation_steps, graph, module)[:2]
    cfg.update(arch="nervenet", critic=critic, output_scale=1.0 if critic else max_action,
               token_layout=token_layout or default_token_layout(cfg["features"], critic))
    return serialize(cfg, tensors, make_metadata(critic, trained_on, training_steps, notes),
                     load_schema_module())


# The robots --verify runs a NerveNet file on, by their own trees (the file's graph kind is made
# from them, as the runtime makes it; every robot fits: NerveNet has no message slots).
NERVENET_VERIFY_ROBOTS = (
    ("walker", [-1, 0, 1, 2, 0, 4, 5]),
    ("flipped walker", [-2, 0, 1, 2, 0, 4, 5]),
    ("humanoid", [-1, 0, 1, 2, 3, 4, 2, 6, 7, 0, 9, 0, 11]),
    ("star", [-1, 0, 0, 0, 0]),
    ("line", [-1, 0, 1, 2, 3]),
    ("single limb", [-1]),
)


def nervenet_model(cfg, canon, saved=None):
    """The PyTorch NerveNet to check against: the saved module, else nervenet_torch's built from
    cfg with the state_dict's weights."""
    import nervenet_torch
    if saved is not None:
        return saved
    model = nervenet_torch.NerveNet(cfg["features"], cfg["outputs"], hidden_dim=cfg["hidden_dim"],
                                    propagation_steps=cfg["propagation_steps"],
                                    mlp_hidden=cfg["mlp_hidden"], graph=cfg["graph"])
    try:
        model.load_state_dict({k: v.float() for k, v in canon.items()})
    except RuntimeError as e:
        raise ConversionError("--verify: the state_dict does not fit nervenet_torch's module: %s"
                              % e)
    return model


def verify_nervenet(state, critic, max_action, prefix, graph, propagation_steps, policy_path,
                    amorph, module=None):
    """Largest |PyTorch - amorph act --parents| over random tokens on NERVENET_VERIFY_ROBOTS,
    and the robots' names."""
    import torch
    cfg, _, canon, saved = nervenet_config(state, prefix, propagation_steps, graph, module)
    model = nervenet_model(cfg, canon, saved)
    model.eval()
    rng = np.random.default_rng(0)
    worst = 0.0
    for _, parents in NERVENET_VERIFY_ROBOTS:
        tokens = rng.standard_normal((len(parents), cfg["features"])).astype(np.float32)
        try:
            with torch.no_grad():
                want = model(torch.from_numpy(tokens), parents).reshape(len(parents), -1).numpy()
        except Exception as e:  # a saved module of another shape or signature
            raise ConversionError("--verify: running the PyTorch model failed: %s" % e)
        if not critic:
            want = max_action * np.tanh(want)
        got = amorph_act(amorph, policy_path, tokens, parents)
        if got.shape != want.shape:
            raise ConversionError("--verify: amorph act gave %s values, PyTorch %s"
                                  % (got.shape, want.shape))
        worst = max(worst, float(np.max(np.abs(got - want))))
    return worst, [name for name, _ in NERVENET_VERIFY_ROBOTS]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--state-dict", required=True, metavar="FILE", help="torch.save'd state_dict")
    ap.add_argument("--arch", choices=("transformer", "smp", "nervenet"), default="transformer",
                    help="the network's architecture (transformer)")
    ap.add_argument("--heads", type=int,
                    help="attention heads (2 in the paper); required for the transformer")
    ap.add_argument("--critic", action="store_true", help="no tanh: per-limb Q values")
    ap.add_argument("--out", required=True, metavar="FILE", help="the policy file to write")
    ap.add_argument("--prefix", help="keep only keys with this prefix (e.g. 'critic1.')")
    ap.add_argument("--pre-norm", action="store_true", help="the layers were built norm_first")
    ap.add_argument("--max-action", type=float, default=1.0, help="actor output scale (1.0)")
    ap.add_argument("--graph", choices=sorted(NERVENET_GRAPH_KINDS),
                    help="smp, nervenet: the graph it was trained on (morphology); full is "
                    "nervenet's only")
    ap.add_argument("--propagation-steps", type=int, metavar="T",
                    help="nervenet: propagation steps (4 in the original); required there")
    ap.add_argument("--msg-dim", type=int, metavar="M",
                    help="smp: message size, where the shapes do not fix it (top-down only)")
    ap.add_argument("--max-children", type=int, metavar="C",
                    help="smp: message slots per limb, where the shapes do not fix it")
    ap.add_argument("--token-layout", help="token contract name (default from the size)")
    ap.add_argument("--trained-on", default="", help="comma-separated morphology names")
    ap.add_argument("--training-steps", type=int, default=0)
    ap.add_argument("--verify", action="store_true",
                    help="run PyTorch and amorph on the same tokens; fail on a mismatch")
    ap.add_argument("--amorph", metavar="PATH", help="the amorph program for --verify")
    args = ap.parse_args(argv)
    smp, nervenet = args.arch == "smp", args.arch == "nervenet"
    if smp or nervenet:
        for flag, given in (("--heads", args.heads is not None), ("--pre-norm", args.pre_norm)):
            if given:
                ap.error("%s is a transformer setting: --arch %s has no attention layers "
                         "(leave %s out)" % (flag, args.arch, flag))
    if smp:
        if args.graph == "full":  # as argparse says it: SMP's --graph choices have no full
            ap.error("argument --graph: invalid choice: 'full' (choose from %s; full is "
                     "--arch nervenet's only)" % ", ".join(repr(g) for g in sorted(GRAPH_KINDS)))
        if args.propagation_steps is not None:
            ap.error("--propagation-steps is a NerveNet setting: give --arch nervenet, or leave "
                     "it out")
    elif nervenet:
        if args.propagation_steps is None:
            ap.error("the following arguments are required for --arch nervenet: "
                     "--propagation-steps (the shapes cannot tell it; 4 in the original)")
        for flag, value in (("--msg-dim", args.msg_dim), ("--max-children", args.max_children)):
            if value is not None:
                ap.error("%s is an SMP setting: --arch nervenet has no message slots (leave it "
                         "out)" % flag)
    else:
        if args.heads is None:
            ap.error("the following arguments are required: --heads")
        for flag, value in (("--graph", args.graph), ("--msg-dim", args.msg_dim),
                            ("--max-children", args.max_children)):
            if value is not None:
                ap.error("%s is an SMP setting: give --arch smp, or leave it out" % flag)
        if args.propagation_steps is not None:
            ap.error("--propagation-steps is a NerveNet setting: give --arch nervenet, or leave "
                     "it out")
    graph = args.graph or "morphology"
    common = dict(critic=args.critic, max_action=args.max_action, prefix=args.prefix,
                  token_layout=args.token_layout,
                  trained_on=[s for s in args.trained_on.split(",") if s],
                  training_steps=args.training_steps,
                  notes="converted from " + os.path.basename(args.state_dict))
    try:
        state, module = load_model(args.state_dict)
        if smp:
            data = convert_smp(state, graph=graph, msg_dim=args.msg_dim,
                               max_children=args.max_children, module=module,
                               on_note=lambda text: print("note: " + text), **common)
        elif nervenet:
            data = convert_nervenet(state, graph=graph, propagation_steps=args.propagation_steps,
                                    module=module, **common)
        else:
            data = convert(state, args.heads, pre_norm=args.pre_norm, **common)
    except ConversionError as e:
        print("torch_to_amorph: " + str(e), file=sys.stderr)
        return 1
    tmp = args.out + ".tmp"
    with open(tmp, "wb") as f:
        f.write(data)
    if args.verify:
        try:
            if smp:
                worst, robots = verify_smp(state, args.critic, args.max_action, args.prefix,
                                           graph, args.msg_dim, args.max_children, tmp,
                                           find_amorph(args.amorph), module)
                what = "%d robots (%s)" % (len(robots), ", ".join(robots))
                hint = "" if args.critic else " (a wrong --max-action?)"
            elif nervenet:
                worst, robots = verify_nervenet(state, args.critic, args.max_action, args.prefix,
                                                graph, args.propagation_steps, tmp,
                                                find_amorph(args.amorph), module)
                what = "%d robots (%s)" % (len(robots), ", ".join(robots))
                hint = " (a wrong --propagation-steps or --graph%s?)" % (
                    "" if args.critic else ", --max-action")
            else:
                worst = verify(state, args.heads, args.critic, args.pre_norm, args.max_action,
                               args.prefix, tmp, find_amorph(args.amorph), module)
                what = "%s limbs" % "/".join(map(str, VERIFY_LIMBS))
                hint = " (a wrong --heads or --pre-norm?)"
        except ConversionError as e:
            os.remove(tmp)
            print("torch_to_amorph: " + str(e), file=sys.stderr)
            return 1
        if not worst <= VERIFY_TOLERANCE:
            os.remove(tmp)
            print("torch_to_amorph: --verify: amorph and PyTorch differ by %.3g (over %g) on "
                  "random tokens of %s: not written%s" % (worst, VERIFY_TOLERANCE, what, hint),
                  file=sys.stderr)
            return 1
        print("verified: amorph and PyTorch agree to %.2g on random tokens of %s" % (worst, what))
    os.replace(tmp, args.out)
    print("wrote %s (%d bytes)" % (args.out, len(data)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
