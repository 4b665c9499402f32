"""Print the scenario-file reference: ``python -m usm_qp.scenarios.reference``."""

from usm_qp.scenarios.loading import schema_markdown

if __name__ == "__main__":
    print(schema_markdown(), end="")
