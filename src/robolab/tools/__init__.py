"""Command-line tools: headless screenshots (shot), benchmarks, load tests."""
