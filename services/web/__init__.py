"""``place-web``: the job system over HTTP (REST, Server-Sent Events), one Zenoh user towards the gateway."""
