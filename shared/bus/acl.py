"""The router's access-control rules: ``deploy/zenoh-acl.json5`` rendered for the identities of one run.

The packaged file is a zenoh ``access_control`` block in which the rules of vehicle-scoped processes are
templates: a rule, subject or policy whose ``id`` holds ``{vehicle}`` stands for one copy per vehicle, with
``{vehicle}`` replaced in its id, usernames, key expressions, subjects and rule references. A template
subject's username (``mds-sim_vehicle-{vehicle}``) decides which copies exist: one for each username of the
router's dictionary that it matches. So ``mds-sim_vehicle-2`` in the dictionary yields the subject
``sim_vehicle-2`` and a policy whose key expressions say ``mds/sim/2/...``; a vehicle with no identity gets
no rules at all. Everything without ``{vehicle}`` is passed through unchanged, and a rendered block renders
to itself.

The block is plain data (what ``zenoh.Config.get_json("access_control")`` returns); this module does not
import zenoh.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Iterable
from typing import Any

from shared.errors import ConfigError

__all__ = ["PLACEHOLDER", "is_template", "render", "template_vehicles"]

PLACEHOLDER = "{vehicle}"
"""Stands for a vehicle id in the ids, usernames and key expressions of a template."""

_ID = r"[A-Za-z0-9][A-Za-z0-9_.\-]{0,127}"


def is_template(entry: dict[str, Any]) -> bool:
    """True for a rule, subject or policy that stands for one copy per vehicle."""
    return PLACEHOLDER in str(entry.get("id", ""))


def _fill(value: Any, vehicle: str) -> Any:
    """``value`` with every ``{vehicle}`` in its strings (nested lists and dicts too) replaced."""
    if isinstance(value, str):
        return value.replace(PLACEHOLDER, vehicle)
    if isinstance(value, list):
        return [_fill(v, vehicle) for v in value]
    if isinstance(value, dict):
        return {k: _fill(v, vehicle) for k, v in value.items()}
    return value


def _username_pattern(template: str) -> re.Pattern[str]:
    before, _, after = template.partition(PLACEHOLDER)
    if PLACEHOLDER in after:
        raise ConfigError(f"access control: username template {template!r} holds {PLACEHOLDER} twice")
    return re.compile(f"{re.escape(before)}(?P<vehicle>{_ID}){re.escape(after)}")


def template_vehicles(subject: dict[str, Any], usernames: Iterable[str]) -> list[str]:
    """The vehicle ids for which ``subject`` (a template) has an identity among ``usernames``, in order."""
    patterns = [_username_pattern(u) for u in subject.get("usernames", [])]
    if not patterns:
        raise ConfigError(f"access control: template subject {subject.get('id')!r} names no username")
    found: dict[str, None] = {}
    for user in usernames:
        for pattern in patterns:
            match = pattern.fullmatch(user)
            if match:
                found[match["vehicle"]] = None
    return list(found)


def render(block: dict[str, Any], usernames: Iterable[str]) -> dict[str, Any]:
    """The ``access_control`` block with every template expanded for the vehicles of ``usernames``.

    Raises :class:`ConfigError` when the templates do not hold together: a template policy whose subject
    is not a template, a template rule used by a plain policy, or a placeholder left after rendering.
    """
    users = list(usernames)
    rules = {r["id"]: r for r in block.get("rules", [])}
    subjects = {s["id"]: s for s in block.get("subjects", [])}
    out_rules = [r for r in block.get("rules", []) if not is_template(r)]
    out_subjects = [s for s in block.get("subjects", []) if not is_template(s)]
    out_policies: list[dict[str, Any]] = []
    copied: set[tuple[str, str, str]] = set()  # (kind, template id, vehicle)
    for policy in block.get("policies", []):
        if not is_template(policy):
            templated = [r for r in policy.get("rules", []) if PLACEHOLDER in r]
            if templated:
                raise ConfigError(f"access control: policy {policy['id']!r} uses template rules {templated}")
            out_policies.append(policy)
            continue
        vehicles: dict[str, None] = {}
        for subject_id in policy.get("subjects", []):
            subject = subjects.get(subject_id)
            if subject is None or not is_template(subject):
                raise ConfigError(
                    f"access control: template policy {policy['id']!r} needs template subjects, "
                    f"not {subject_id!r}"
                )
            vehicles.update(dict.fromkeys(template_vehicles(subject, users)))
        for vehicle in vehicles:
            out_policies.append(_fill(copy.deepcopy(policy), vehicle))
            for subject_id in policy["subjects"]:
                if ("subject", subject_id, vehicle) not in copied:
                    copied.add(("subject", subject_id, vehicle))
                    out_subjects.append(_fill(copy.deepcopy(subjects[subject_id]), vehicle))
            for rule_id in policy.get("rules", []):
                if PLACEHOLDER not in rule_id or ("rule", rule_id, vehicle) in copied:
                    continue
                if rule_id not in rules:
                    raise ConfigError(f"access control: policy {policy['id']!r} names no rule {rule_id!r}")
                copied.add(("rule", rule_id, vehicle))
                out_rules.append(_fill(copy.deepcopy(rules[rule_id]), vehicle))
    rendered = {**block, "rules": out_rules, "subjects": out_subjects, "policies": out_policies}
    left = [e["id"] for e in (*out_rules, *out_subjects, *out_policies) if PLACEHOLDER in repr(e)]
    if left:
        raise ConfigError(f"access control: {PLACEHOLDER} left unrendered in {left}")
    return rendered
