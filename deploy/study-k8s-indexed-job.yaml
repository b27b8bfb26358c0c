# A population study as a Kubernetes Indexed Job: completions = shards, each pod runs
# shard $JOB_COMPLETION_INDEX of 16 into a shared volume; merge afterwards with
#   daf study merge --config /config/bd7-stock.toml /results
# kubectl apply -f deploy/study-k8s-indexed-job.yaml
apiVersion: batch/v1
kind: Job
metadata:
  name: daf-study-bd7
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 8
  backoffLimit: 32          # a rerun resumes: finished crossings are never recomputed
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: study
          image: daf:latest
          command: ["sh", "-c"]
          args:
            - daf study --config /config/bd7-stock.toml --out /results --shard "${JOB_COMPLETION_INDEX}/16"
          resources:
            requests: { cpu: "2", memory: "512Mi" }
          volumeMounts:
            - { name: config, mountPath: /config }
            - { name: results, mountPath: /results }
      volumes:
        - name: config
          configMap: { name: daf-study-config }
        - name: results
          persistentVolumeClaim: { claimName: daf-study-results }
