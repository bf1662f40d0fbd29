"""Second-stage validation: the plugins a protocol names exist, load, and accept their params;
object sets open and hold enough valid objects for every condition."""

from __future__ import annotations

from pathlib import Path

from pydantic import ValidationError

from .. import registry
from ..errors import MissingDependencyError, ObjectSetError, ProtocolError, UnknownPluginError


def _params_error(file: str, prefix: str, exc: ValidationError) -> ProtocolError:
    e = exc.errors()[0]
    field = ".".join([prefix] + [str(p) for p in e["loc"]])
    msg = "unknown key" if e["type"] == "extra_forbid" or e["type"] == "extra_forbidden" else e["msg"]
    return ProtocolError(file, field, msg, e.get("input", ...) if e["type"] != "missing" else ...)


def _check_policy(entry, where: str, file: str, backend_name: str, backend_cls) -> None:
    from ..policy import Policy

    try:
        cls = registry.policies.load(entry.name)
    except UnknownPluginError as exc:
        raise ProtocolError(file, f"{where}.name", str(exc)) from None
    if not (isinstance(cls, type) and issubclass(cls, Policy)):
        raise ProtocolError(file, f"{where}.name", f"{entry.name!r} is not a benchbin Policy class")
    try:
        cls.Config.model_validate(entry.params)
    except ValidationError as exc:
        raise _params_error(file, f"{where}.params", exc) from None
    if cls.needs_state and not backend_cls.grants_state:
        raise ProtocolError(
            file,
            f"{where}.name",
            f"{entry.name!r} needs full simulator state, which backend {backend_name!r} does not grant",
        )


def check_protocol(protocol, file: str) -> dict:
    """Raise ProtocolError / UnknownPluginError / PluginLoadError on the first problem; return a summary."""
    from ..objects import open_object_set

    base_dir = Path(file).resolve().parent
    try:
        backend_cls = registry.backends.load(protocol.backend.name)
    except UnknownPluginError as exc:
        raise ProtocolError(file, "backend.name", str(exc)) from None
    try:
        backend_cls.check_available()
    except MissingDependencyError as exc:
        raise ProtocolError(file, "backend.name", str(exc), protocol.backend.name) from None
    try:
        backend_config = backend_cls.Config.model_validate(protocol.backend.params)
    except ValidationError as exc:
        raise _params_error(file, "backend.params", exc) from None
    from ..backends.heap.finger_shape import check_pad

    check_pad(protocol.gripper, backend_config, file)
    policies = []
    for i, entry in enumerate(protocol.policy_entries()):
        _check_policy(entry, f"policies.{i}", file, protocol.backend.name, backend_cls)
        policies.append(entry.key)
    if protocol.dataset is not None and protocol.dataset.rollout_policy is not None:
        _check_policy(
            protocol.dataset.rollout_policy, "dataset.rollout_policy", file, protocol.backend.name, backend_cls
        )
    sets = {}
    for i, cond in enumerate(protocol.conditions):
        spec = protocol.objects_for(cond)
        where = f"conditions.{i}.objects" if cond.objects is not None else "objects"
        key = spec.model_dump_json()
        if key not in sets:
            if spec.set is not None:
                try:
                    registry.objectsets.entry(spec.set)
                except UnknownPluginError as exc:
                    raise ProtocolError(file, f"{where}.set", str(exc)) from None
            try:
                sets[key] = open_object_set(spec, base_dir)
                sets[key].valid_names()
            except ObjectSetError as exc:
                raise ProtocolError(file, where, str(exc)) from None
        n_valid = len(sets[key].valid_names())
        if cond.heap.count is not None and cond.heap.count > n_valid:
            raise ProtocolError(
                file,
                f"conditions.{i}.heap.count",
                f"needs {cond.heap.count} distinct objects but the object set has {n_valid}",
                cond.heap.count,
            )
    if protocol.train is not None:
        from ..learn.train import config_from_dict

        config_from_dict(protocol.train.config, f"{file}: train.config")
        if protocol.train.kind is not None:
            from ..learn.baselines import fit_params

            fit_params(protocol.train.kind, protocol.train.baseline, protocol.seed, f"{file}: train.baseline")
        ref = protocol.train.dataset
        ds = base_dir / ref.path
        if not (ds / "manifest.json").exists() and ref.protocol is None:
            raise ProtocolError(file, "train.dataset", f"{ds} is not a dataset and no 'protocol' builds it")
        if ref.protocol is not None and not (base_dir / ref.protocol).is_file():
            raise ProtocolError(file, "train.dataset.protocol", "file not found", ref.protocol)
        if protocol.train.init is not None and not (base_dir / protocol.train.init).is_file():
            raise ProtocolError(file, "train.init", "model card not found (train it first)", protocol.train.init)
    if protocol.classification is not None:
        c = protocol.classification
        from ..learn.baselines import fit_params

        for kind in sorted({e.kind for e in c.classifiers} - {"gqcnn"}):
            fit_params(kind, c.baseline, protocol.seed, f"{file}: classification.baseline")
        ds = base_dir / c.dataset.path
        if not (ds / "manifest.json").exists() and c.dataset.protocol is None:
            raise ProtocolError(file, "classification.dataset", f"{ds} is not a dataset and no 'protocol' builds it")
        for i, e in enumerate(c.classifiers):
            if not (base_dir / e.model).is_file():
                if e.build is None:
                    raise ProtocolError(
                        file,
                        f"classification.classifiers.{i}.model",
                        "model card not found and no 'build' protocol trains it",
                        e.model,
                    )
                if not (base_dir / e.build).is_file():
                    raise ProtocolError(file, f"classification.classifiers.{i}.build", "file not found", e.build)
    if protocol.dataset is not None:
        if protocol.policies:
            raise ProtocolError(
                file,
                "policies",
                "a dataset protocol runs its own supervisor (or its dataset.rollout_policy); remove 'policies'",
            )
        spec = protocol.objects
        if spec.set is not None:
            try:
                registry.objectsets.entry(spec.set)
            except UnknownPluginError as exc:
                raise ProtocolError(file, "objects.set", str(exc)) from None
        try:
            objs = open_object_set(spec, base_dir)
            sets[spec.model_dump_json()] = objs
            objs.valid_names()
        except ObjectSetError as exc:
            raise ProtocolError(file, "objects", str(exc)) from None
    return {
        "name": protocol.name,
        "backend": f"{protocol.backend.name} ({protocol.backend.execution})",
        "policies": policies,
        "conditions": [(c.name, c.trials) for c in protocol.conditions],
        "objects": {k: len(s.valid_names()) for k, s in sets.items()},
        "trials": sum(c.trials for c in protocol.conditions) * len(policies),
    }
