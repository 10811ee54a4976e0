"""Print the settings schema (every key, what it allows, its default) as a Markdown table."""
from app.settings import schema_markdown


def add_arguments(parser):
    pass


def run(args) -> int:
    print(schema_markdown())
    return 0
