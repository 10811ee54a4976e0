"""Print the settings schema (every key, what it allows, its default) as a Markdown table, and what
each `auto` setting resolves to on this GPU."""
from app.settings import schema_markdown


def add_arguments(parser):
    parser.add_argument("--no-gpu", action="store_true",
                        help="the schema alone: do not open a GL context to resolve the auto settings")


def run(args) -> int:
    print(schema_markdown())
    if not args.no_gpu:
        print()
        print("\n".join(auto_lines()))
    return 0


def auto_lines() -> list[str]:
    """The auto settings as this GPU resolves them (the defaults: no scene, preset or --set)."""
    from app.errors import PsmlabError
    from app.gpu.context import create_headless_context
    from app.profile import PATH_KEYS, resolution_for, resolve, value_text
    from app.settings import Settings

    try:
        ctx = create_headless_context()
    except PsmlabError as exc:
        return [f"auto: not resolved here ({exc})"]
    try:
        renderer, res = str(ctx.info.get("GL_RENDERER", "")), resolution_for(ctx)
    finally:
        ctx.release()
    _, origins = resolve(Settings(), res)
    out = [f"## auto on this GPU: {renderer}", "", res.describe(), *[f"(refused: {p})" for p in res.problems], "",
           "| key | auto resolves to | from |", "| --- | --- | --- |"]
    for pk in PATH_KEYS:
        value, origin = origins[pk.key]
        if pk.per is not None and res.profile is not None and pk.key in res.profile.choices:
            per = res.profile.choices[pk.key].value
            value = ", ".join(f"{pk.per}={k}: {v}" for k, v in per.items())
        out.append(f"| `{pk.key}` | {value_text(value)} | {origin} |")
    return out
