def test_docs_topic_tables_match_the_registry():
    from autopilot.ulog.doc import check_doc

    problems = check_doc()
    assert problems == [], "\n".join(problems) + "\nregenerate: python -m autopilot.ulog.doc --write"
