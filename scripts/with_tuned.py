#!/usr/bin/env python3
"""A campaign file with the keys of a tuned `[controller]` (the GAINS.toml `pneubench tune`
writes, every key but `scheme`) set in each of its `controller = { ... }` inline tables (the
`[defaults]` one and the cases'), keeping only the cases whose name ends with SUFFIX when one
is given. The campaign's controllers must be inline tables, as in examples/dead_time_recipe.toml
and the control campaign's `*_robust` cases; a campaign without any gets none of the keys.

    pneubench tune recipe.toml --scheme dsmc --bound move_landing_m=0.0005:0.005 \\
        --bound move_landing_speed_mps=0.01:0.1 --out out/tuned.toml
    python3 scripts/with_tuned.py out/tuned.toml examples/dead_time_recipe.toml out/recipe_tuned.toml
    python3 scripts/with_tuned.py out/tuned.toml crates/pneubench-lab/campaigns/control.toml \\
        out/control_tuned.toml _robust
    pneubench campaign out/control_tuned.toml --out out/control_tuned --trace none
    python3 scripts/control_table.py out/control_tuned/results.json
"""
import re
import sys
import tomllib


def main(tuned_path, source_path, out_path, suffix=None):
    tuned = tomllib.load(open(tuned_path, "rb"))["controller"]
    tuned.pop("scheme", None)
    source = open(source_path).read()
    head, *cases = re.split(r"(?m)^(?=\[\[cases\]\])", source)
    if suffix:
        name = re.compile(r'(?m)^name = "[^"]*' + re.escape(suffix) + '"')
        cases = [c for c in cases if name.search(c)]

    def set_keys(match):
        body = match.group(1)
        for key, value in tuned.items():
            text = "true" if value is True else "false" if value is False else repr(value)
            pattern = re.compile(r"(?<![\w])" + re.escape(key) + r" = [^,}]+")
            if pattern.search(body):
                body = pattern.sub(f"{key} = {text}", body)
            else:
                body = body.rstrip() + f", {key} = {text} "
        return "controller = {" + body + "}"

    out = re.sub(r"controller = \{([^{}]*)\}", set_keys, head + "".join(cases))
    open(out_path, "w").write(out)


if __name__ == "__main__":
    if len(sys.argv) not in (4, 5):
        sys.exit(__doc__)
    main(*sys.argv[1:])
