"""The graph section -> a `HybridAutomaton` (``automaton:``) or a `PetriNet` (``petri:``), with resets."""
from __future__ import annotations

from .automaton import Edge, HybridAutomaton, Mode
from .build_context import BuildContext, always_true, names_of
from .errors import did_you_mean, known_names
from .graph_base import Reset
from .merge import resolve_bases
from .petri import Place, PetriNet, Transition
from .schema import RESET_PARAMS, check_map
from .spec import PrimitiveSpec
from .yamlsrc import Y

__all__ = ["GraphBuilder"]


class GraphBuilder:
    """Builds the task graph of one skill over its built primitives (shares the `BuildContext`)."""

    def __init__(self, ctx: BuildContext):
        self.ctx = ctx
        self.env, self.P = ctx.env, ctx.P
        self.kinds, self.failed = ctx.kinds, ctx.failed
        self.expr, self.crit = ctx.expr, ctx.crit

    # -- resets ------------------------------------------------------------------------------
    def resets(self, node: Y | None, prims: dict[str, PrimitiveSpec], where: str) -> list[Reset]:
        out: list[Reset] = []
        if node is None:
            return out
        for pname, params in node.v.items():
            ploc = node.kloc.get(pname, node.loc)
            if pname in self.failed:
                continue
            if pname not in prims:
                self.P.error(f"{where}: reset of unknown primitive '{pname}'{did_you_mean(pname, prims, self.failed)}"
                             f"{known_names(prims, 'the primitives')}", ploc)
                continue
            if not isinstance(params.v, dict) or not params.v:
                self.P.error(f"{where}: reset of '{pname}' must be a mapping {{param: expression}}, e.g. {{g: goal_b}}", params.loc)
                continue
            allowed = RESET_PARAMS[self.kinds.get(pname, "discrete")]
            for param, ex in params.v.items():
                kl = params.kloc.get(param, params.loc)
                if param not in allowed:
                    hint = {"goal": " (did you mean 'g'?)", "duration": " (did you mean 'tau'?)"}.get(
                        param, did_you_mean(param, allowed))
                    self.P.error(f"{where}: '{pname}' has no resettable parameter '{param}'{hint}; "
                                 f"allowed: {', '.join(allowed)}", kl)
                    continue
                if not isinstance(ex.v, (str, int, float)) or isinstance(ex.v, bool):
                    self.P.error(f"{where}: reset {pname}.{param} must be an expression, got {ex.kind}", ex.loc)
                    continue
                want = allowed[param]
                c = self.expr(ex, want, "reset", prims[pname].dims if want == "vec" else None)
                if c is not None:
                    out.append(Reset(pname, param, c))
                    if param == "g":
                        prims[pname].goal_set = True
        return out

    def _active(self, node: Y | None, prims: dict[str, PrimitiveSpec], where: str) -> tuple[str, ...]:
        if node is None:
            return ()
        out = []
        for n, loc in names_of(node):
            if n in self.failed:
                continue
            if n not in prims:
                self.P.error(f"{where}: unknown primitive '{n}'{did_you_mean(n, prims, self.failed)}"
                             f"{known_names(prims, 'the primitives')}", loc)
            elif n in out:
                self.P.error(f"{where}: primitive '{n}' listed twice", loc)
            else:
                out.append(n)
        return tuple(out)

    # -- automaton -------------------------------------------------------------------------------
    def automaton(self, node: Y, prims, order, criteria) -> HybridAutomaton | None:
        P = self.P
        if not check_map(node, "automaton", "automaton", P) or "modes" not in node.v:
            return None
        mnode = node.v["modes"]
        if not mnode.v:
            P.error("automaton: 'modes' is empty", mnode.loc)
            return None
        entries = resolve_bases(mnode, "mode", P)
        modes: list[Mode] = []
        raw_exits: list[tuple[Mode, Y]] = []
        for name, e in entries.items():
            what = f"mode '{name}'"
            loc = mnode.kloc.get(name, e.loc)
            if not check_map(e, "mode", what, P):
                continue
            v = e.v
            m = Mode(name, self._active(v.get("active"), prims, what), loc=loc,
                     final=bool(v["final"].v) if "final" in v else False)
            if "invariant" in v:
                m.invariant = self.expr(v["invariant"], "bool", "invariant")
            if "on_violation" in v:
                if "invariant" not in v:
                    P.error(f"{what}: 'on_violation' without an 'invariant'", v["on_violation"].loc)
                m.on_violation = v["on_violation"].v
            m.resets = self.resets(v.get("reset"), prims, what)
            modes.append(m)
            if "exits" in v:
                raw_exits.append((m, v["exits"]))
        names = {m.name for m in modes}
        for m in modes:
            if m.on_violation is not None and m.on_violation not in entries:
                P.error(f"mode '{m.name}': on_violation mode '{m.on_violation}' does not exist"
                        f"{did_you_mean(m.on_violation, entries)}{known_names(entries, 'the modes')}", entries[m.name].v["on_violation"].loc)
        for m, ex in raw_exits:
            for i, en in enumerate(ex.v):
                what = f"mode '{m.name}' exit {i + 1}"
                if not check_map(en, "edge", what, P) or "to" not in en.v:
                    continue
                ev = en.v
                tgt = ev["to"].v
                if tgt not in entries:
                    P.error(f"{what}: unknown target mode '{tgt}'{did_you_mean(tgt, entries)}"
                            f"{known_names(entries, 'the modes')}", ev["to"].loc)
                    continue
                guard = self.crit(ev["when"], None, "guard") if "when" in ev else always_true(self.env, en.loc)
                restart = self._active(ev.get("restart"), prims, f"{what} restart")
                if guard is None:
                    continue
                m.exits.append(Edge(m.name, tgt, guard, self.resets(ev.get("reset"), prims, what), restart, en.loc,
                                    ev["name"].v if "name" in ev else f"{m.name}->{tgt}"))
        start = node.v["start"].v if "start" in node.v else next(iter(entries))
        if start not in entries:
            P.error(f"automaton: start mode '{start}' does not exist{did_you_mean(start, entries)}"
                    f"{known_names(entries, 'the modes')}", node.v["start"].loc)
        elif start not in names:
            return None
        if not any(m.final for m in modes):
            P.error("automaton: no mode is 'final: true', so the skill never completes", mnode.loc)
        if P.errors:
            return None
        return HybridAutomaton(modes, start, order, criteria, self.env)

    # -- Petri net ---------------------------------------------------------------------------------
    def _arcs(self, node: Y | None, places: dict, what: str) -> dict[str, int]:
        out: dict[str, int] = {}
        if node is None:
            return out
        items = [(k, node.v[k].v, node.kloc.get(k, node.loc)) for k in node.v] if isinstance(node.v, dict) \
            else [(n, 1, loc) for n, loc in names_of(node)]
        for n, w, loc in items:
            if n not in places:
                self.P.error(f"{what}: unknown place '{n}'{did_you_mean(n, places)}"
                             f"{known_names(places, 'the places')}", loc)
                continue
            out[n] = out.get(n, 0) + int(w)
        return out

    def _marking(self, node: Y, places: dict, what: str) -> dict[str, int] | None:
        if isinstance(node.v, (str, list, dict)):
            if isinstance(node.v, list) and not all(isinstance(i.v, str) for i in node.v):
                self.P.error(f"{what}: a marking lists place names", node.loc)
                return None
            return self._arcs(node, places, what)
        self.P.error(f"{what}: expected a place, a list of places or {{place: tokens}}, got {node.kind}", node.loc)
        return None

    def petri(self, node: Y, prims, order, criteria) -> PetriNet | None:
        P = self.P
        if not check_map(node, "petri", "petri", P) or not {"places", "transitions", "marking", "final"} <= set(node.v):
            return None
        pnode, tnode = node.v["places"], node.v["transitions"]
        pentries = resolve_bases(pnode, "place", P) if pnode.v else {}
        if not pentries:
            P.error("petri: 'places' is empty", pnode.loc)
            return None
        places: list[Place] = []
        for name, e in pentries.items():
            what = f"place '{name}'"
            if not check_map(e, "place", what, P):
                continue
            v = e.v
            pl = Place(name, self._active(v.get("active"), prims, what), loc=pnode.kloc.get(name, e.loc),
                       capacity=v["capacity"].v if "capacity" in v else None)
            if "invariant" in v:
                pl.invariant = self.expr(v["invariant"], "bool", "invariant")
            if "on_violation" in v:
                if "invariant" not in v:
                    P.error(f"{what}: 'on_violation' without an 'invariant'", v["on_violation"].loc)
                pl.on_violation = v["on_violation"].v
                if pl.on_violation not in pentries:
                    P.error(f"{what}: on_violation place '{pl.on_violation}' does not exist"
                            f"{did_you_mean(pl.on_violation, pentries)}{known_names(pentries, 'the places')}", v["on_violation"].loc)
            pl.resets = self.resets(v.get("reset"), prims, what)
            places.append(pl)
        transitions: list[Transition] = []
        tentries = resolve_bases(tnode, "transition", P) if tnode.v else {}
        if not tentries:
            P.error("petri: 'transitions' is empty", tnode.loc)
        for name, e in tentries.items():
            what = f"transition '{name}'"
            if not check_map(e, "transition", what, P):
                continue
            v = e.v
            ins = self._arcs(v.get("in"), pentries, what)
            outs = self._arcs(v.get("out"), pentries, what)
            if not ins and "in" not in v:
                P.error(f"{what}: no input places ('in: [...]'): it would fire every tick and create tokens", e.loc)
            guard = self.crit(v["when"], None, "guard") if "when" in v else always_true(self.env, e.loc)
            restart = self._active(v.get("restart"), prims, f"{what} restart")
            if guard is None:
                continue
            transitions.append(Transition(name, ins, outs, guard, self.resets(v.get("reset"), prims, what), restart,
                                          tnode.kloc.get(name, e.loc)))
        marking = self._marking(node.v["marking"], pentries, "petri marking")
        if marking is not None and not any(marking.values()):
            P.error("petri: the initial marking is empty", node.v["marking"].loc)
        finals = []
        fnode = node.v["final"]
        if not fnode.v:
            P.error("petri: 'final' lists no marking, so the skill never completes", fnode.loc)
        for f in fnode.v:
            fm = self._marking(f, pentries, "petri final marking")
            if fm is not None:
                finals.append(fm)
        for p in places:
            if p.capacity is not None and marking is not None and marking.get(p.name, 0) > p.capacity:
                P.error(f"place '{p.name}': initial marking {marking[p.name]} exceeds its capacity {p.capacity}", p.loc)
        if P.errors or marking is None or len(places) != len(pentries):
            return None
        return PetriNet(places, transitions, marking, finals, order, criteria, self.env)
