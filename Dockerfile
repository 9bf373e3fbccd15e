# epicycle in a container: installed the same way as `make install`, `epicycle` as entry point.
FROM python:3.11.7-slim-bookworm

RUN useradd --create-home --uid 10001 epicycle
WORKDIR /opt/epicycle
COPY pyproject.toml README.md ./
COPY epicycle ./epicycle
COPY configs ./configs
RUN python -m pip install --no-cache-dir '.[all]'

USER epicycle
WORKDIR /home/epicycle
ENTRYPOINT ["epicycle"]
CMD ["--help"]
