# One image for every piperack node; the service's command selects the node.
# The install step is scripts/setup_env.sh, the same script `make run`, `make test` and CI use.
FROM python:3.11-slim-bookworm

RUN apt-get update \
 && apt-get install -y --no-install-recommends make iproute2 \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/piperack
COPY . /opt/piperack
ENV PIPERACK_VENV=/opt/venv PIPERACK_PYTHON=python3.11
RUN bash scripts/setup_env.sh
ENV PATH=/opt/venv/bin:$PATH

CMD ["piperack", "--help"]
