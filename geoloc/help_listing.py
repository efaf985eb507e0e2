"""What ``--help`` lists: the config groups this app accepts, with the options it accepts in each.

Hydra's own ``$APP_CONFIG_GROUPS`` lists every folder of ``conf/`` for every app (``world`` and
``views`` for geoloc-train, which rejects them). The help template of ``conf/hydra/default.yaml``
calls the resolver ``geoloc_help_groups`` instead: the groups of the running app's defaults tree
(``hydra.runtime.choices``), and in each the options whose own defaults override only groups the app
has (``experiment=paper/fusion/add`` overrides ``/model``: listed by geoloc-train, not by geoloc-eval)
and, for a global option, whose sections are sections of the app's config (``paper/culling/culling_50``
sets ``evaluation``: not listed by geoloc-prepare); a sweep is listed when the app accepts its rows.
Hydra's groups (``hydra/launcher``, ...) stay in ``--hydra-help``. It needs Hydra alone, so it sits on the
ground floor beside ``geoloc.naming``, which registers the resolver with the others (every composition path
imports it for ``CONF_DIR``).
"""

from __future__ import annotations

from collections.abc import Collection
from typing import Any

from omegaconf import OmegaConf


class _Repository:
    """Hydra's config repository of the running app, each config loaded once (a sweep's rows are experiments)."""

    def __init__(self) -> None:
        from hydra.core.global_hydra import GlobalHydra

        self.repo = GlobalHydra.instance().config_loader().repository
        self.loaded: dict[str, Any] = {}

    def options(self, group: str, skip: Collection[str]) -> list[str]:
        """The options of ``group``, those of its sub-folders as ``sub/option`` (sub-folders in ``skip`` are
        groups of their own, e.g. ``model/point_encoder``)."""
        from hydra.core.object_type import ObjectType

        found = [str(o) for o in self.repo.get_group_options(group, ObjectType.CONFIG)]
        for sub in self.repo.get_group_options(group, ObjectType.GROUP):
            if f"{group}/{sub}" not in skip:
                found += [f"{sub}/{o}" for o in self.options(f"{group}/{sub}", skip)]
        return sorted(found)

    def load(self, path: str) -> Any:
        if path not in self.loaded:
            self.loaded[path] = self.repo.load_config(path)
        return self.loaded[path]

    def accepted(self, group: str, option: str, groups: Collection[str], root: Any) -> bool:
        """Whether an app with the defaults-tree ``groups`` and the config ``root`` takes ``group=option`` (and,
        for a sweep, its rows)."""
        from hydra.core.default_element import GroupDefault

        loaded = self.load(f"{group}/{option}")
        if loaded is None:
            return False
        base = f"{group}/{option}".rsplit("/", 1)[0]
        for default in loaded.defaults_list or []:
            if isinstance(default, GroupDefault) and default.override:  # override /model: add
                name = str(default.group)
                if (name[1:] if name.startswith("/") else f"{base}/{name}") not in groups:
                    return False
        if group == "sweep":
            rows = OmegaConf.select(loaded.config, "hydra.sweeper.params.experiment")
            return all(self.accepted("experiment", r.strip(), groups, root)
                       for r in str(rows or "").split(",") if r.strip())
        if (loaded.header or {}).get("package") == "_global_":
            # a section it configures (evaluation:, model:) must be one of the app's; plain labels (paper_row) may
            # be new
            sections = [k for k, v in loaded.config.items() if OmegaConf.is_dict(v) and k != "hydra"]
            return all(k in root for k in sections)
        return True


def _compact(options: list[str]) -> list[str]:
    """``a, b, paper/fusion/{add, concat}``: options of one sub-folder share its prefix."""
    by_folder: dict[str, list[str]] = {}
    for option in options:
        folder, _, name = option.rpartition("/")
        by_folder.setdefault(folder, []).append(name)
    return [", ".join(names) if not folder else f"{folder}/{{{', '.join(names)}}}"
            for folder, names in by_folder.items()]


def app_groups(*, _root_: Any) -> str:
    """The ``group: options`` lines of the running app (Hydra's help; no app running: a note saying so).

    ``_root_`` is the composed config of the app (OmegaConf passes it to the resolver)."""
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig

    if not (HydraConfig.initialized() and GlobalHydra.instance().is_initialized()):
        return "(the groups are listed by the app's --help)"
    repo = _Repository()
    choices = HydraConfig.get().runtime.choices
    every = [str(g) for g in choices]  # an option may override one of Hydra's groups (/hydra/sweeper)
    groups = [g for g in every if not (g == "hydra" or g.startswith("hydra/"))]
    lines = []
    for group in sorted(groups):
        options = [o for o in repo.options(group, groups) if repo.accepted(group, o, every, _root_)]
        if not options:
            continue  # an optional group with nothing in it (local) or none this app accepts
        folders = _compact(options)
        lines += [f"{group}: {folders[0]}", *[f"{' ' * len(group)}  {f}" for f in folders[1:]]]
    # string.Template runs over the help text after this: a literal $ must be doubled
    return "\n".join(lines).replace("$", "$$")
