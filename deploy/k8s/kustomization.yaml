# t2reward on Kubernetes: `kubectl apply -k deploy/k8s` (see deploy/README.md).
# The VLM it talks to (vLLM, GPUs) is a separate kustomization, deploy/k8s/vllm, so
# the two scale and roll out independently.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

namespace: t2reward

resources:
  - namespace.yaml
  - secret.yaml
  - deployment.yaml
  - service.yaml
  - service-headless.yaml
  - hpa.yaml
  - pdb.yaml
  - servicemonitor.yaml

# The image built from the repository's Dockerfile, pushed to your registry:
#   kustomize edit set image t2reward=registry.example.com/t2reward:0.1.0
images:
  - name: t2reward
    newTag: 0.1.0

configMapGenerator:
  # The server's configuration, mounted at /etc/t2reward/config/t2reward.toml. The
  # generated name carries a hash of the content, so a change rolls the pods.
  - name: t2reward-config
    files:
      - t2reward.toml
  # Prompt templates replacing the built-in ones, one file per template named as in
  # crates/vlm/prompts/ (say objects_caption.j2 copied here and edited); templates not
  # listed stay the built-in ones. Mounted at /etc/t2reward/prompts.
  - name: t2reward-prompts
    files: []
