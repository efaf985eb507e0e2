# A sweep's jobs on a SLURM cluster (hydra-submitit-launcher's submitit_slurm), each job one Lightning DDP run
# over nodes x gpus_per_node GPUs: one task (process) per GPU, which Lightning's SLURM environment turns into
# DDP ranks. Pair it with trainer=slurm (devices and num_nodes from SLURM's variables), e.g.
#   geoloc-train -m sweep=fusion scale=paper hydra/launcher=slurm trainer=slurm dataset_dir=<prepared folder> \
#     hydra.launcher.partition=gpu hydra.launcher.gpus_per_node=4 hydra.launcher.nodes=2 hydra.launcher.timeout_min=1440
# The same with the plugin's own config: hydra/launcher=submitit_slurm hydra.launcher.tasks_per_node=<G>
# hydra.launcher.gpus_per_node=<G> trainer=slurm. Give a prepared dataset_dir: every task would otherwise
# prepare the default city at once. Logs: <sweep folder>/.submitit/<job id>/.
defaults:
  - submitit_slurm

partition: null          # the SLURM partition (sbatch --partition)
nodes: 1                 # nodes per job (Trainer num_nodes)
gpus_per_node: 4         # GPUs per node (Trainer devices; the paper trained on 4)
tasks_per_node: ${.gpus_per_node}   # one process per GPU: what Lightning's DDP under SLURM expects
cpus_per_task: 8         # data-loading workers per process (data.num_workers at scale=paper: 8)
mem_gb: null             # memory per node; null: the partition's default
timeout_min: 1440        # wall-clock limit of each job in minutes (60 epochs at scale=paper)
# resubmit on timeout; a job resumes with ckpt_path=last (geoloc-train resumes exactly from the last checkpoint)
max_num_timeout: 0
